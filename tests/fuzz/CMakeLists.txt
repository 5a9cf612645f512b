# SPDX-License-Identifier: GPL-3.0-or-later
# libFuzzer targets over everything that reads bytes from outside. Built by scripts/test
# with clang (-DNXTLOOP_FUZZ=ON), with address and undefined sanitizers.
add_executable(fuzz_protocol protocol_fuzz.cpp)
target_compile_options(fuzz_protocol PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_protocol PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_protocol PRIVATE nxtloop_protocol nxtloop_warnings)
