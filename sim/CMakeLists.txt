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

# The emulated USB bus (umockdev): a library of its own, since it needs umockdev's preload
# at run time and only USB tests and `nxtemu --usb` link it.
pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
add_library(nxtloop_sim_usb STATIC usb_nxt_bus.cpp)
target_link_libraries(nxtloop_sim_usb PUBLIC nxtloop_sim PRIVATE PkgConfig::UMOCKDEV nxtloop_warnings)
