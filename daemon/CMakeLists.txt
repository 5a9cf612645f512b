# SPDX-License-Identifier: GPL-3.0-or-later
# Robots as running things, and the programs.
# Three parts, one library (each folder's README says what it owns and may include):
#   loop/     a robot's real-time loop: the experiment's cycle, the fixed-rate loop and its
#             failsafe, the telemetry writer, the brick connection, the controller choice
#   cli/      the nxtloop commands (run, compare, fuzzy, surface, export, info, helper)
#   service/  nxtloopd: the classroom configuration, robots as running things, the HTTP
#             server and API, the dashboard
add_library(nxtloop_daemon STATIC
  loop/brick_connection.cpp
  loop/controller_choice.cpp
  loop/deadline_grid.cpp
  loop/experiment.cpp
  loop/run_loop.cpp
  loop/telemetry.cpp
  cli/adapters_command.cpp
  cli/compare_command.cpp
  cli/fuzzy_commands.cpp
  cli/helper_command.cpp
  cli/helper_scripts.cpp
  cli/info_command.cpp
  cli/run_command.cpp
  service/classroom_config.cpp
  service/bounded_json.cpp
  service/classroom_robot.cpp
  service/http_api.cpp
  service/http_server.cpp
  service/mqtt_bridge.cpp
  service/robot_commands.cpp
  service/robot_json.cpp
)
target_compile_definitions(nxtloop_daemon PRIVATE
  NXTLOOP_SOURCE_SCRIPTS="${PROJECT_SOURCE_DIR}/scripts"
  NXTLOOP_INSTALLED_SCRIPTS="${CMAKE_INSTALL_FULL_DATADIR}/nxtloop/scripts")
find_package(nlohmann_json REQUIRED)
find_package(tomlplusplus REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
find_package(OpenSSL REQUIRED)
target_link_libraries(nxtloop_daemon PUBLIC nxtloop_protocol nxtloop_control nxtloop_fuzzylite nxtloop_sim
  PRIVATE nxtloop_warnings tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  OpenSSL::SSL PkgConfig::MOSQUITTO)

add_executable(nxtloop cli/nxtloop_main.cpp)
target_link_libraries(nxtloop PRIVATE nxtloop_daemon CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtloop PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtloop RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/plot_surface.py ${PROJECT_SOURCE_DIR}/scripts/plot_run.py ${PROJECT_SOURCE_DIR}/scripts/plot_compare.py DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/scripts)

add_executable(nxtloopd service/nxtloopd_main.cpp)
target_link_libraries(nxtloopd PRIVATE nxtloop_daemon CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtloopd PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtloopd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The service's unit, the udev rule and the example configuration, in the usual places.
configure_file(${PROJECT_SOURCE_DIR}/scripts/nxtloopd.service ${CMAKE_CURRENT_BINARY_DIR}/nxtloopd.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nxtloopd.service DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/scripts/70-lego-nxt.rules DESTINATION lib/udev/rules.d)
install(FILES ${PROJECT_SOURCE_DIR}/daemon/examples/classroom.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/examples)

# The dashboard: our page, and uPlot fetched from the npm registry at build time (vendored
# into the build tree, never committed).
find_program(NPM_EXECUTABLE npm REQUIRED)
set(UPLOT_VERSION 1.6.32)
set(dashboard_dir ${CMAKE_CURRENT_BINARY_DIR}/dashboard)
set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
file(MAKE_DIRECTORY ${npm_dir} ${dashboard_dir}/vendor)
add_custom_command(
  OUTPUT ${dashboard_dir}/vendor/uPlot.iife.min.js ${dashboard_dir}/vendor/uPlot.min.css
  COMMAND ${CMAKE_COMMAND} -E make_directory ${dashboard_dir}/vendor ${npm_dir}
  COMMAND ${NPM_EXECUTABLE} pack uplot@${UPLOT_VERSION} --silent --pack-destination ${npm_dir}
  COMMAND ${CMAKE_COMMAND} -E tar xzf ${npm_dir}/uplot-${UPLOT_VERSION}.tgz
  COMMAND ${CMAKE_COMMAND} -E copy ${npm_dir}/package/dist/uPlot.iife.min.js ${npm_dir}/package/dist/uPlot.min.css
          ${npm_dir}/package/LICENSE ${dashboard_dir}/vendor/
  WORKING_DIRECTORY ${npm_dir}
  COMMENT "Fetching uPlot ${UPLOT_VERSION} from the npm registry"
  VERBATIM)
# The MQTT client for the browser (MIT), the same way: the dashboard reads the broker over
# its websockets listener when the daemon has [mqtt] websocket_url.
set(MQTTJS_VERSION 5.17.0)
add_custom_command(
  OUTPUT ${dashboard_dir}/vendor/mqtt.min.js
  COMMAND ${CMAKE_COMMAND} -E make_directory ${dashboard_dir}/vendor ${npm_dir}/mqtt
  COMMAND ${NPM_EXECUTABLE} pack mqtt@${MQTTJS_VERSION} --silent --pack-destination ${npm_dir}/mqtt
  COMMAND ${CMAKE_COMMAND} -E chdir ${npm_dir}/mqtt ${CMAKE_COMMAND} -E tar xzf mqtt-${MQTTJS_VERSION}.tgz
  COMMAND ${CMAKE_COMMAND} -E copy ${npm_dir}/mqtt/package/dist/mqtt.min.js ${dashboard_dir}/vendor/mqtt.min.js
  COMMAND ${CMAKE_COMMAND} -E copy ${npm_dir}/mqtt/package/LICENSE.md ${dashboard_dir}/vendor/mqtt.LICENSE.md
  WORKING_DIRECTORY ${npm_dir}
  COMMENT "Fetching mqtt.js ${MQTTJS_VERSION} from the npm registry"
  VERBATIM)
set(dashboard_sources index.html dashboard.js dashboard.css)
set(dashboard_outputs)
foreach(f IN LISTS dashboard_sources)
  add_custom_command(OUTPUT ${dashboard_dir}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/service/dashboard/${f} ${dashboard_dir}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/service/dashboard/${f} VERBATIM)
  list(APPEND dashboard_outputs ${dashboard_dir}/${f})
endforeach()
add_custom_target(dashboard ALL DEPENDS ${dashboard_outputs} ${dashboard_dir}/vendor/uPlot.iife.min.js
  ${dashboard_dir}/vendor/mqtt.min.js)
add_dependencies(nxtloopd dashboard)
target_compile_definitions(nxtloop_daemon PRIVATE NXTLOOP_BUILD_DASHBOARD="${dashboard_dir}"
  NXTLOOP_INSTALLED_DASHBOARD="${CMAKE_INSTALL_FULL_DATADIR}/nxtloop/dashboard")
install(DIRECTORY ${dashboard_dir}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/nxtloop/dashboard)
