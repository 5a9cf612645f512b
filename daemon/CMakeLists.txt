# SPDX-License-Identifier: GPL-3.0-or-later
# Robots as running things, and the programs.
add_library(nxtloop_daemon STATIC
  brick_connection.cpp
  experiment.cpp
  fuzzy_commands.cpp
  helper_scripts.cpp
  info_command.cpp
  run_command.cpp
  run_loop.cpp
  telemetry.cpp
)
target_compile_definitions(nxtloop_daemon PRIVATE
  NXTLOOP_SOURCE_SCRIPTS="${PROJECT_SOURCE_DIR}/scripts"
  NXTLOOP_INSTALLED_SCRIPTS="${CMAKE_INSTALL_FULL_DATADIR}/nxtloop/scripts")
target_link_libraries(nxtloop_daemon PUBLIC nxtloop_protocol nxtloop_control nxtloop_sim PRIVATE nxtloop_warnings)

add_executable(nxtloop nxtloop_main.cpp)
target_link_libraries(nxtloop PRIVATE nxtloop_daemon CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtloop PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtloop RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/plot_surface.py ${PROJECT_SOURCE_DIR}/scripts/plot_run.py DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/scripts)
