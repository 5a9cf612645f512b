// SPDX-License-Identifier: GPL-3.0-or-later
// The TCP link on loopback, against a scripted brick.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "protocol/brick_client.hpp"
#include "protocol/tcp_link.hpp"
#include "tests/support/stream_peer.hpp"

namespace nxtloop::protocol {
namespace {

using testing::Bytes;

// A listening socket on an ephemeral loopback port.
struct Listener {
  UniqueFd fd;
  std::uint16_t port = 0;
};

Listener listen_loopback(int family) {
  Listener l;
  l.fd.reset(::socket(family, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!l.fd.valid()) return l;
  sockaddr_storage ss{};
  socklen_t len = 0;
  if (family == AF_INET) {
    auto* a = reinterpret_cast<sockaddr_in*>(&ss);
    a->sin_family = AF_INET;
    a->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    len = sizeof *a;
  } else {
    auto* a = reinterpret_cast<sockaddr_in6*>(&ss);
    a->sin6_family = AF_INET6;
    a->sin6_addr = in6addr_loopback;
    len = sizeof *a;
  }
  if (::bind(l.fd.get(), reinterpret_cast<sockaddr*>(&ss), len) != 0 || ::listen(l.fd.get(), 1) != 0) {
    l.fd.reset();
    return l;
  }
  ::getsockname(l.fd.get(), reinterpret_cast<sockaddr*>(&ss), &len);
  l.port = ntohs(family == AF_INET ? reinterpret_cast<sockaddr_in*>(&ss)->sin_port
                                   : reinterpret_cast<sockaddr_in6*>(&ss)->sin6_port);
  return l;
}

std::vector<Bytes> battery_brick(std::span<const std::uint8_t> req) {
  if (req[1] == 0x0b) return {Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}};
  return {};
}

TEST(TcpLink, TalksToABrickOnIpv4Loopback) {
  auto l = listen_loopback(AF_INET);
  ASSERT_TRUE(l.fd.valid());
  auto link = open_tcp("127.0.0.1", l.port, Milliseconds{2000});
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ((*link)->name(), "tcp:127.0.0.1:" + std::to_string(l.port));
  testing::StreamPeer peer{UniqueFd{::accept(l.fd.get(), nullptr, nullptr)}, battery_brick};
  BrickClient client{**link};
  auto battery = client.get_battery_level();
  ASSERT_TRUE(battery.ok()) << battery.error().message();
  EXPECT_EQ(battery->millivolts, 9000);
}

TEST(TcpLink, TalksToABrickOnIpv6Loopback) {
  auto l = listen_loopback(AF_INET6);
  if (!l.fd.valid()) GTEST_SKIP() << "no IPv6 loopback here";
  auto link = open_tcp("::1", l.port, Milliseconds{2000});
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ((*link)->name(), "tcp:[::1]:" + std::to_string(l.port));
  testing::StreamPeer peer{UniqueFd{::accept(l.fd.get(), nullptr, nullptr)}, battery_brick};
  BrickClient client{**link};
  EXPECT_TRUE(client.get_battery_level().ok());
}

TEST(TcpLink, NobodyListeningIsAConnectError) {
  auto l = listen_loopback(AF_INET);
  const auto port = l.port;
  l.fd.reset();  // the port is now closed
  auto link = open_tcp("127.0.0.1", port, Milliseconds{2000});
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.error().code, Errc::ConnectFailed);
  EXPECT_NE(link.error().message().find("is nxtemu listening there?"), std::string::npos);
}

}  // namespace
}  // namespace nxtloop::protocol
