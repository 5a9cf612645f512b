# SPDX-License-Identifier: GPL-3.0-or-later
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(nxtloop_test_support STATIC support/scripted_link.cpp support/fake_i2c_brick.cpp
  support/stream_peer.cpp support/child_process.cpp)
target_link_libraries(nxtloop_test_support PUBLIC nxtloop_protocol GTest::gtest PRIVATE nxtloop_warnings)

function(nxtloop_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE nxtloop_test_support nxtloop_daemon GTest::gtest_main nxtloop_warnings)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
endfunction()

nxtloop_test(protocol_tests
  protocol/brick_client_test.cpp
  protocol/brick_spec_test.cpp
  protocol/codec_reject_test.cpp
  protocol/codec_roundtrip_test.cpp
  protocol/codec_vectors_test.cpp
  protocol/commands_test.cpp
  protocol/fiber_loop_test.cpp
  protocol/framing_test.cpp
  protocol/helper_contract_test.cpp
  protocol/hitechnic_compass_test.cpp
  protocol/read_io_map_test.cpp
  protocol/rfcomm_stream_link_test.cpp
  protocol/serial_link_pty_test.cpp
  protocol/status_test.cpp
  protocol/tcp_link_test.cpp
  protocol/usb_link_test.cpp
)
target_compile_definitions(protocol_tests PRIVATE NXTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
nxtloop_test(control_tests
  control/fuzzy_pd_test.cpp
  control/gain_limits_test.cpp
  control/laws_test.cpp
  control/odometry_test.cpp
)
target_link_libraries(control_tests PRIVATE nxtloop_control)

# Against fuzzylite 6 (Debian's libfuzzylite-dev, a test-only dependency).
pkg_check_modules(FUZZYLITE REQUIRED IMPORTED_TARGET fuzzylite)
nxtloop_test(fuzzylite_tests control/fuzzylite_test.cpp)
target_link_libraries(fuzzylite_tests PRIVATE nxtloop_control PkgConfig::FUZZYLITE)
# A binary of its own: it replaces the global operator new to count allocations.
nxtloop_test(fuzzylite_controller_tests control/fuzzylite_controller_test.cpp control/fuzzylite_limits_test.cpp)
target_link_libraries(fuzzylite_controller_tests PRIVATE nxtloop_fuzzylite)
target_compile_definitions(fuzzylite_controller_tests PRIVATE NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
target_compile_options(fuzzylite_controller_tests PRIVATE -Wno-mismatched-new-delete)

nxtloop_test(sim_tests
  sim/brick_server_faults_test.cpp
  sim/emulated_brick_test.cpp
  sim/file_store_test.cpp
  sim/firmware_conformance_test.cpp
  sim/helper_model_test.cpp
  sim/nxt_motor_test.cpp
  sim/nxtemu_test.cpp
  sim/read_io_map_test.cpp
  sim/rfcomm_emulator_test.cpp
  sim/robot_config_test.cpp
)
target_link_libraries(sim_tests PRIVATE nxtloop_sim)
target_compile_definitions(sim_tests PRIVATE NXTEMU_BIN="$<TARGET_FILE:nxtemu>")
add_dependencies(sim_tests nxtemu)
nxtloop_test(daemon_tests daemon/cli_options_test.cpp daemon/fuzzy_commands_test.cpp daemon/info_command_test.cpp
  daemon/real_link_test.cpp daemon/run_test.cpp daemon/controller_choice_test.cpp daemon/adapters_command_test.cpp
  daemon/deadline_grid_test.cpp)
if(NXTLOOP_BRICK_HELPER)
  # The brick helper end to end: its .rxe (built by nbc) uploaded to the emulator.
  nxtloop_test(helper_tests daemon/helper_mode_test.cpp daemon/helper_kill_test.cpp)
  target_compile_definitions(helper_tests PRIVATE NXTLOOP_BIN="$<TARGET_FILE:nxtloop>"
    NXTEMU_BIN="$<TARGET_FILE:nxtemu>" NXTLOOP_HELPER_RXE_PATH="${NXTLOOP_HELPER_RXE}")
  add_dependencies(helper_tests nxtloop nxtemu)
endif()
# The programs themselves, for their options: bad values exit 2 with one line.
target_compile_definitions(daemon_tests PRIVATE NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples"
  NXTLOOP_BIN="$<TARGET_FILE:nxtloop>"
  NXTLOOPD_BIN="$<TARGET_FILE:nxtloopd>" NXTEMU_BIN="$<TARGET_FILE:nxtemu>")
add_dependencies(daemon_tests nxtloop nxtloopd nxtemu)

# A binary of its own: it replaces the global operator new to count allocations.
nxtloop_test(protocol_alloc_tests protocol/codec_alloc_test.cpp)
target_compile_options(protocol_alloc_tests PRIVATE -Wno-mismatched-new-delete)

# The libusb link against emulated bricks on a umockdev bus: needs umockdev's preload.
find_library(UMOCKDEV_PRELOAD NAMES libumockdev-preload.so.0 libumockdev-preload.so REQUIRED)
add_executable(sim_usb_tests sim/usb_emulation_test.cpp sim/usb_backpressure_test.cpp)
target_link_libraries(sim_usb_tests PRIVATE nxtloop_sim_usb GTest::gtest_main nxtloop_warnings)
set(usb_preload "${UMOCKDEV_PRELOAD}")
if(NXTLOOP_SANITIZE)
  # The sanitizer runtime must come first among preloaded libraries.
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE asan_runtime
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(usb_preload "${asan_runtime}:${UMOCKDEV_PRELOAD}")
endif()
# One value, colon-separated: a semicolon would split the property list.
gtest_discover_tests(sim_usb_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 ENVIRONMENT "LD_PRELOAD=${usb_preload}")

# A binary of its own: it replaces the global operator new to count a cycle's allocations.
nxtloop_test(daemon_alloc_tests daemon/cycle_alloc_test.cpp)
target_compile_definitions(daemon_alloc_tests PRIVATE NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
if(NXTLOOP_BRICK_HELPER)
  target_compile_definitions(daemon_alloc_tests PRIVATE NXTLOOP_WITH_HELPER=1)
endif()
# Its operator new/delete pair malloc and free on purpose.
target_compile_options(daemon_alloc_tests PRIVATE -Wno-mismatched-new-delete)
# A fiber's stack against a fuzzy system at every limit, evaluated and in a whole run.
nxtloop_test(fiber_stack_tests daemon/fiber_stack_test.cpp)
target_link_libraries(fiber_stack_tests PRIVATE PkgConfig::FUZZYLITE)

# nxtemu --usb -- COMMAND: clients in their own processes.
add_executable(sim_usb_nxtemu_tests sim/usb_nxtemu_test.cpp)
target_link_libraries(sim_usb_nxtemu_tests PRIVATE nxtloop_test_support nxtloop_sim GTest::gtest_main nxtloop_warnings)
target_compile_definitions(sim_usb_nxtemu_tests PRIVATE NXTEMU_BIN="$<TARGET_FILE:nxtemu>"
  NXTLOOP_BIN="$<TARGET_FILE:nxtloop>" PYUSB_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/scripts/pyusb_nxt.py")
add_dependencies(sim_usb_nxtemu_tests nxtemu nxtloop)
if(NXTLOOP_BRICK_HELPER)
  target_compile_definitions(sim_usb_nxtemu_tests PRIVATE NXTLOOP_HELPER_RXE_PATH="${NXTLOOP_HELPER_RXE}")
endif()
# Under the sanitizers the child programs start with umockdev preloaded ahead of ASan.
gtest_discover_tests(sim_usb_nxtemu_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120
  ENVIRONMENT "ASAN_OPTIONS=verify_asan_link_order=0:detect_leaks=0")

# The classroom service over loopback HTTP.
find_package(nlohmann_json REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
nxtloop_test(classroom_tests daemon/classroom_test.cpp daemon/hostile_client_test.cpp)
target_link_libraries(classroom_tests PRIVATE nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
target_compile_definitions(classroom_tests PRIVATE NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
if(NXTLOOP_BRICK_HELPER)
  target_compile_definitions(classroom_tests PRIVATE NXTLOOP_WITH_HELPER=1)
endif()
nxtloop_test(http_server_tests daemon/http_server_test.cpp)
nxtloop_test(telemetry_durability_tests daemon/telemetry_durability_test.cpp)
nxtloop_test(nxtloopd_kill_tests daemon/nxtloopd_kill_test.cpp)
target_link_libraries(nxtloopd_kill_tests PRIVATE nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
target_compile_definitions(nxtloopd_kill_tests PRIVATE NXTLOOPD_BIN="$<TARGET_FILE:nxtloopd>")
add_dependencies(nxtloopd_kill_tests nxtloopd)
# The fault campaign, short: 4 robots, 45 s, an episode every 4 s a robot (bench/ has the long form).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME FaultCampaign.Short COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/bench/fault_campaign.py
  ${PROJECT_BINARY_DIR} --robots 4 --minutes 0.75 --gap 4 --streams 8 --bad-per-s 10 --check)
set_tests_properties(FaultCampaign.Short PROPERTIES TIMEOUT 240)
# The hostile-client campaign, short: every attack of issue 24 for about 3 s, judged on what a test may
# (answers, crashes, memory, motor powers; no wall-clock limit: bench/README.md has the timed form).
if(TARGET nxtloopd AND TARGET nxtemu)
  add_test(NAME hostile_campaign_short COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/bench/hostile_campaign.py
    ${PROJECT_BINARY_DIR} --short --check --liveness)
  set_tests_properties(hostile_campaign_short PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
endif()
target_link_libraries(http_server_tests PRIVATE PkgConfig::HTTPLIB)

# The dashboard in headless Chromium.
nxtloop_test(dashboard_tests daemon/dashboard_chromium_test.cpp support/headless_chromium.cpp)
target_link_libraries(dashboard_tests PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
target_compile_definitions(dashboard_tests PRIVATE NXTLOOPD_BIN="$<TARGET_FILE:nxtloopd>"
  NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
add_dependencies(dashboard_tests nxtloopd)

# Daemons joined through a real mosquitto broker on loopback.
pkg_check_modules(MOSQUITTO_CLIENT REQUIRED IMPORTED_TARGET libmosquitto)
nxtloop_test(mqtt_tests daemon/mqtt_test.cpp support/headless_chromium.cpp)
target_link_libraries(mqtt_tests PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json PkgConfig::MOSQUITTO_CLIENT)
target_compile_definitions(mqtt_tests PRIVATE NXTLOOPD_BIN="$<TARGET_FILE:nxtloopd>"
  NXTLOOP_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/daemon/examples")
add_dependencies(mqtt_tests nxtloopd)
