# SPDX-License-Identifier: GPL-3.0-or-later
# The emulated NXT brick and the nxtemu program.
find_package(tomlplusplus REQUIRED)
add_library(nxtloop_sim STATIC
  brick_server.cpp
  emulated_brick.cpp
  fault_plan.cpp
  file_store.cpp
  helper_model.cpp
  hitechnic_compass_model.cpp
  link_latency.cpp
  memory_link.cpp
  nxt_motor.cpp
  robot_config.cpp
)
target_link_libraries(nxtloop_sim PUBLIC nxtloop_protocol PRIVATE nxtloop_warnings tomlplusplus::tomlplusplus)
target_sources(nxtloop_sim PRIVATE stream_server.cpp)

# The emulated USB bus (umockdev): a library of its own, since it needs umockdev's preload
# at run time and only USB tests and `nxtemu --usb` link it.
pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
add_library(nxtloop_sim_usb STATIC usb_nxt_bus.cpp)
target_link_libraries(nxtloop_sim_usb PUBLIC nxtloop_sim PRIVATE PkgConfig::UMOCKDEV nxtloop_warnings)
find_library(UMOCKDEV_PRELOAD_LIB NAMES libumockdev-preload.so.0 libumockdev-preload.so)
get_filename_component(umockdev_preload_dir "${UMOCKDEV_PRELOAD_LIB}" DIRECTORY)
target_compile_definitions(nxtloop_sim_usb PRIVATE NXTLOOP_UMOCKDEV_PRELOAD_DIR="${umockdev_preload_dir}")

add_executable(nxtemu nxtemu_main.cpp)
target_link_libraries(nxtemu PRIVATE nxtloop_sim nxtloop_sim_usb CLI11::CLI11 nxtloop_warnings)
target_compile_definitions(nxtemu PRIVATE NXTLOOP_VERSION="${PROJECT_VERSION}")
install(TARGETS nxtemu RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

