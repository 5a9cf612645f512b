# SPDX-License-Identifier: GPL-3.0-or-later
# One Google Benchmark binary for the whole project: build/bench/nxtloop_bench.
find_package(benchmark REQUIRED)
pkg_check_modules(FUZZYLITE REQUIRED IMPORTED_TARGET fuzzylite)
add_executable(nxtloop_bench control_bench.cpp protocol_bench.cpp run_bench.cpp sim_bench.cpp)
target_compile_definitions(nxtloop_bench PRIVATE NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
target_link_libraries(nxtloop_bench PRIVATE nxtloop_daemon nxtloop_control nxtloop_protocol nxtloop_sim PkgConfig::FUZZYLITE benchmark::benchmark_main nxtloop_warnings)

# The system calls of a cycle and nothing else: the peer of bench/whole_process.py.
add_executable(syscall_floor syscall_floor.cpp)
target_link_libraries(syscall_floor PRIVATE nxtloop_protocol nxtloop_warnings)
