# SPDX-License-Identifier: GPL-3.0-or-later
# Robots as running things, and the programs.
add_library(nxtloop_daemon STATIC
  brick_connection.cpp
  classroom_config.cpp
  classroom_robot.cpp
  experiment.cpp
  fuzzy_commands.cpp
  helper_scripts.cpp
  http_api.cpp
  info_command.cpp
  run_command.cpp
  run_loop.cpp
  telemetry.cpp
)
target_compile_definitions(nxtloop_daemon PRIVATE
  NXTLOOP_SOURCE_SCRIPTS="${PROJECT_SOURCE_DIR}/scripts"
  NXTLOOP_INSTALLED_SCRIPTS="${CMAKE_INSTALL_FULL_DATADIR}/nxtloop/scripts")
find_package(nlohmann_json REQUIRED)
find_package(tomlplusplus REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
target_link_libraries(nxtloop_daemon PUBLIC nxtloop_protocol nxtloop_control nxtloop_sim
  PRIVATE nxtloop_warnings tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)

add_executable(nxtloop nxtloop_main.cpp)
target_link_libraries(nxtloop PRIVATE nxtloop_daemon CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtloop PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtloop RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/plot_surface.py ${PROJECT_SOURCE_DIR}/scripts/plot_run.py DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/scripts)

add_executable(nxtloopd nxtloopd_main.cpp)
target_link_libraries(nxtloopd PRIVATE nxtloop_daemon CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtloopd PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtloopd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The service's unit, the udev rule and the example configuration, in the usual places.
configure_file(${PROJECT_SOURCE_DIR}/scripts/nxtloopd.service ${CMAKE_CURRENT_BINARY_DIR}/nxtloopd.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nxtloopd.service DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/scripts/70-lego-nxt.rules DESTINATION lib/udev/rules.d)
install(FILES ${PROJECT_SOURCE_DIR}/daemon/examples/classroom.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/examples)
