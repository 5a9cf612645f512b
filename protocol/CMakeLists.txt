# SPDX-License-Identifier: GPL-3.0-or-later
# The NXT wire format, framing, links, brick client and sensor drivers.
add_library(nxtloop_protocol STATIC
  brick_client.cpp
  brick_spec.cpp
  clock.cpp
  codec.cpp
  error.cpp
  framing.cpp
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
target_link_libraries(nxtloop_protocol
  PUBLIC fmt::fmt spdlog::spdlog
  PRIVATE nxtloop_warnings PkgConfig::LIBUSB PkgConfig::BLUEZ)
target_include_directories(nxtloop_protocol PUBLIC ${PROJECT_SOURCE_DIR})
