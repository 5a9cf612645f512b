# SPDX-License-Identifier: GPL-3.0-or-later
# One Google Benchmark binary for the whole project: build/bench/nxtloop_bench.
find_package(benchmark REQUIRED)
add_executable(nxtloop_bench protocol_bench.cpp sim_bench.cpp)
target_link_libraries(nxtloop_bench PRIVATE nxtloop_protocol nxtloop_sim benchmark::benchmark_main nxtloop_warnings)
