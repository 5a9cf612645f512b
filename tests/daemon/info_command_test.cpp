// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop info` when the brick cannot be reached: one line that says why, a non-zero exit,
// no hang.
#include <gtest/gtest.h>
#include <sys/socket.h>

#include <bluetooth/bluetooth.h>
#include <bluetooth/rfcomm.h>

#include <cstdio>
#include <string>

#include "daemon/cli/info_command.hpp"

namespace nxtloop::daemon {
namespace {

struct Captured {
  int status = 0;
  std::string out;
  std::string err;
};

std::string slurp(std::FILE* f) {
  std::string s;
  std::rewind(f);
  char buf[512];
  while (std::fgets(buf, sizeof buf, f) != nullptr) s += buf;
  return s;
}

Captured info(const std::string& brick) {
  std::FILE* out = std::tmpfile();
  std::FILE* err = std::tmpfile();
  Captured c;
  c.status = run_info(InfoOptions{brick, protocol::Milliseconds{200}}, out, err);
  c.out = slurp(out);
  c.err = slurp(err);
  std::fclose(out);
  std::fclose(err);
  return c;
}

int lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(InfoCommand, AMalformedSpecExitsTwoAndShowsTheForms) {
  auto c = info("serial:/dev/ttyS0");
  EXPECT_EQ(c.status, 2);
  EXPECT_EQ(lines(c.err), 1);
  EXPECT_NE(c.err.find("tcp:<host>:<port>"), std::string::npos);
}

TEST(InfoCommand, AMissingSerialDeviceIsOneLine) {
  auto c = info("tty:/dev/rfcomm-nxtloop-missing");
  EXPECT_EQ(c.status, 1);
  EXPECT_EQ(lines(c.err), 1);
  EXPECT_EQ(c.err.rfind("nxtloop: brick tty:/dev/rfcomm-nxtloop-missing: ", 0), 0u) << c.err;
  EXPECT_TRUE(c.out.empty());
}

TEST(InfoCommand, NoBluetoothStackIsOneLine) {
  const int probe = ::socket(AF_BLUETOOTH, SOCK_STREAM, BTPROTO_RFCOMM);
  if (probe >= 0) {
    ::close(probe);
    GTEST_SKIP() << "this machine has Bluetooth";
  }
  auto c = info("bt:00:16:53:0A:0B:0C");
  EXPECT_EQ(c.status, 1);
  EXPECT_EQ(lines(c.err), 1);
  EXPECT_NE(c.err.find("Bluetooth is not available on this machine"), std::string::npos) << c.err;
}

TEST(InfoCommand, ClosedTcpPortIsOneLine) {
  auto c = info("tcp:127.0.0.1:1");
  EXPECT_EQ(c.status, 1);
  EXPECT_EQ(lines(c.err), 1);
  EXPECT_NE(c.err.find("is nxtemu listening there?"), std::string::npos) << c.err;
}

}  // namespace
}  // namespace nxtloop::daemon
