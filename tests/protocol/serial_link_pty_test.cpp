// SPDX-License-Identifier: GPL-3.0-or-later
// The serial link on a real pseudo-terminal, as /dev/rfcommN would be, against a scripted
// brick on the master side.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include "protocol/brick_client.hpp"
#include "protocol/serial_link.hpp"
#include "tests/support/stream_peer.hpp"

namespace nxtloop::protocol {
namespace {

using testing::Bytes;

struct Pty {
  UniqueFd master;
  std::string slave_path;
};

Pty open_pty() {
  UniqueFd master{::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC)};
  EXPECT_TRUE(master.valid());
  EXPECT_EQ(::grantpt(master.get()), 0);
  EXPECT_EQ(::unlockpt(master.get()), 0);
  const char* path = ::ptsname(master.get());
  EXPECT_NE(path, nullptr);
  std::string slave = path != nullptr ? path : "";
  return {std::move(master), slave};
}

TEST(SerialLinkPty, TalksToABrickOnAPseudoTerminal) {
  auto pty = open_pty();
  auto link = open_serial(pty.slave_path);
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ((*link)->name(), "tty:" + pty.slave_path);
  testing::StreamPeer peer{std::move(pty.master), [](std::span<const std::uint8_t> req) -> std::vector<Bytes> {
                             if (req[1] == 0x0b) return {Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}};
                             if (req[1] == 0x0d) return {Bytes{0x02, 0x0d, 0x00, 0x60, 0xEA, 0x00, 0x00}};
                             return {};
                           }};
  BrickClient client{**link};
  auto battery = client.get_battery_level();
  ASSERT_TRUE(battery.ok()) << battery.error().message();
  EXPECT_EQ(battery->millivolts, 9000);
  auto sleep = client.keep_alive();
  ASSERT_TRUE(sleep.ok()) << sleep.error().message();
  EXPECT_EQ(sleep->milliseconds, 60000u);
}

TEST(SerialLinkPty, RawModePassesControlBytesUntouched) {
  auto pty = open_pty();
  auto link = open_serial(pty.slave_path);
  ASSERT_TRUE(link.ok()) << link.error().message();
  // CR, LF, ^C, ^D, XON, XOFF, DEL: a cooked terminal would eat or translate every one.
  const Bytes telegram{0x02, 0x0d, 0x0a, 0x03, 0x04, 0x11, 0x13, 0x7f, 0x1a, 0x0d};
  testing::write_all(pty.master.get(), testing::framed(telegram));
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = (*link)->receive(buf, Milliseconds{2000});
  ASSERT_TRUE(n.ok()) << n.error().message();
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n)), telegram);

  ASSERT_TRUE((*link)->send(telegram, Milliseconds{2000}).ok());
  Bytes echoed(telegram.size() + 2);
  std::size_t got = 0;
  while (got < echoed.size()) {
    const ssize_t r = ::read(pty.master.get(), echoed.data() + got, echoed.size() - got);
    ASSERT_GT(r, 0);
    got += static_cast<std::size_t>(r);
  }
  EXPECT_EQ(echoed, testing::framed(telegram));
}

TEST(SerialLinkPty, AClosedMasterIsADisconnect) {
  auto pty = open_pty();
  auto link = open_serial(pty.slave_path);
  ASSERT_TRUE(link.ok()) << link.error().message();
  pty.master.reset();
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = (*link)->receive(buf, Milliseconds{2000});
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.error().code, Errc::Disconnected);
}

TEST(SerialLink, AMissingDeviceSaysHowToMakeOne) {
  auto link = open_serial("/dev/rfcomm-nxtloop-test-missing");
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.error().code, Errc::NoDevice);
  EXPECT_NE(link.error().message().find("rfcomm bind"), std::string::npos);
}

TEST(SerialLink, AFileThatIsNotATerminalIsRefused) {
  auto link = open_serial("/dev/null");
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.error().code, Errc::NotSupported);
}

}  // namespace
}  // namespace nxtloop::protocol
