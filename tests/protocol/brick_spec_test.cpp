// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include "protocol/brick_spec.hpp"

namespace nxtloop::protocol {
namespace {

TEST(BrickSpec, ParsesEveryForm) {
  EXPECT_EQ(*parse_brick_spec("usb"), BrickSpec{UsbSpec{}});
  EXPECT_EQ(*parse_brick_spec("usb:00:16:53:0a:0b:0c"), BrickSpec{UsbSpec{"0016530A0B0C"}});
  EXPECT_EQ(*parse_brick_spec("bt:00:16:53:0a:0b:0c"), (BrickSpec{BluetoothSpec{"00:16:53:0A:0B:0C", ""}}));
  EXPECT_EQ(*parse_brick_spec("bt:hci1/00:16:53:0a:0b:0c"), (BrickSpec{BluetoothSpec{"00:16:53:0A:0B:0C", "hci1"}}));
  EXPECT_EQ(*parse_brick_spec("bt:HCI12/00:16:53:0A:0B:0C"), (BrickSpec{BluetoothSpec{"00:16:53:0A:0B:0C", "hci12"}}));
  EXPECT_EQ(*parse_brick_spec("bt:00:1a:7d:da:71:13/00:16:53:0A:0B:0C"),
            (BrickSpec{BluetoothSpec{"00:16:53:0A:0B:0C", "00:1A:7D:DA:71:13"}}));
  EXPECT_EQ(*parse_brick_spec("tty:/dev/rfcomm0"), BrickSpec{TtySpec{"/dev/rfcomm0"}});
  EXPECT_EQ(*parse_brick_spec("tcp:127.0.0.1:9000"), (BrickSpec{TcpSpec{"127.0.0.1", 9000}}));
  EXPECT_EQ(*parse_brick_spec("tcp:[::1]:9000"), (BrickSpec{TcpSpec{"::1", 9000}}));
  EXPECT_EQ(*parse_brick_spec("tcp:localhost:1"), (BrickSpec{TcpSpec{"localhost", 1}}));
  EXPECT_EQ(*parse_brick_spec("emu"), BrickSpec{EmulatorSpec{}});
}

TEST(BrickSpec, PrintsWhatItParses) {
  for (const char* text : {"usb", "usb:0016530A0B0C", "bt:00:16:53:0A:0B:0C", "bt:hci1/00:16:53:0A:0B:0C",
                           "bt:00:1A:7D:DA:71:13/00:16:53:0A:0B:0C", "tty:/dev/rfcomm0",
                           "tcp:127.0.0.1:9000", "tcp:[::1]:9000", "emu"}) {
    auto spec = parse_brick_spec(text);
    ASSERT_TRUE(spec.ok()) << text;
    EXPECT_EQ(to_string(*spec), text);
  }
}

TEST(BrickSpec, MalformedSpecsShowTheAcceptedForms) {
  for (const char* text : {"", "usb:", "bt:00:16:53", "bt:00-16-53-0A-0B-0C", "bt:0016530A0B0CFF",
                           "tcp:host", "tcp::9000", "tcp:host:0", "tcp:host:65536", "tcp:host:12x",
                           "tcp:::1:9000", "tcp:[::1:9000", "serial:/dev/ttyS0", "emulator", "tty:",
                           "usb:not a serial", "bt:hci/00:16:53:0A:0B:0C", "bt:hcix/00:16:53:0A:0B:0C",
                           "bt:hci1/", "bt:/00:16:53:0A:0B:0C", "bt:hci1/00:16:53", "bt:wlan0/00:16:53:0A:0B:0C"}) {
    auto spec = parse_brick_spec(text);
    ASSERT_FALSE(spec.ok()) << text;
    EXPECT_NE(spec.error().find("usb, usb:<serial>, bt:<address>, bt:<adapter>/<address>, tty:<path>, "
                                "tcp:<host>:<port> or emu"),
              std::string::npos)
        << spec.error();
  }
}

}  // namespace
}  // namespace nxtloop::protocol
