# SPDX-License-Identifier: GPL-3.0-or-later
# The emulated NXT brick and the nxtemu program.
find_package(tomlplusplus REQUIRED)
add_library(nxtloop_sim STATIC
  brick_server.cpp
  emulated_brick.cpp
  hitechnic_compass_model.cpp
  link_latency.cpp
  memory_link.cpp
  nxt_motor.cpp
  robot_config.cpp
)
target_link_libraries(nxtloop_sim PUBLIC nxtloop_protocol PRIVATE nxtloop_warnings tomlplusplus::tomlplusplus)
target_sources(nxtloop_sim PRIVATE stream_server.cpp)

add_executable(nxtemu nxtemu_main.cpp)
target_link_libraries(nxtemu PRIVATE nxtloop_sim CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtemu PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtemu RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
