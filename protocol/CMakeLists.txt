# SPDX-License-Identifier: GPL-3.0-or-later
# The NXT wire format, framing, links, brick client and sensor drivers.
add_library(nxtloop_protocol STATIC
  brick_client.cpp
  brick_spec.cpp
  clock.cpp
  codec.cpp
  error.cpp
  fiber_loop.cpp
  framing.cpp
  helper_client.cpp
  helper_contract.cpp
  hitechnic_compass.cpp
  logging.cpp
  opcode.cpp
  open_link.cpp
  rfcomm_link.cpp
  serial_link.cpp
  socket_connect.cpp
  status.cpp
  stream_link.cpp
  tcp_link.cpp
  usb_link.cpp
)
# Boost.Context (libboost-context-dev) switches the fiber loop's stacks (fiber_loop.hpp).
find_package(Boost 1.74 REQUIRED COMPONENTS context)
target_link_libraries(nxtloop_protocol
  PUBLIC fmt::fmt spdlog::spdlog
  PRIVATE nxtloop_warnings PkgConfig::LIBUSB PkgConfig::BLUEZ Boost::context)
target_include_directories(nxtloop_protocol PUBLIC ${PROJECT_SOURCE_DIR})

# The brick helper: an NXC program compiled with nbc into the build tree (never committed),
# which the host uploads to a brick (protocol/helper/CONTRACT.md).
if(NXTLOOP_BRICK_HELPER)
  add_subdirectory(helper)
  add_dependencies(nxtloop_protocol nxtloop_brick_helper)
  get_filename_component(helper_name "${NXTLOOP_HELPER_RXE}" NAME)
  set_source_files_properties(helper_client.cpp PROPERTIES COMPILE_DEFINITIONS
    "NXTLOOP_HELPER_RXE=\"${NXTLOOP_HELPER_RXE}\";NXTLOOP_HELPER_INSTALLED=\"${CMAKE_INSTALL_FULL_DATADIR}/nxtloop/${helper_name}\"")
endif()
