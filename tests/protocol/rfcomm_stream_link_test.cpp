// SPDX-License-Identifier: GPL-3.0-or-later
// The RFCOMM link's stream logic through a socketpair seam: the same StreamLink that
// open_rfcomm returns once BlueZ has connected, with the socket's far end played by the test.
#include <gtest/gtest.h>
#include <sys/socket.h>

#include <bluetooth/bluetooth.h>
#include <bluetooth/hci.h>
#include <bluetooth/rfcomm.h>

#include <cerrno>
#include <thread>

#include "protocol/brick_client.hpp"
#include "protocol/rfcomm_link.hpp"
#include "protocol/stream_link.hpp"
#include "tests/support/stream_peer.hpp"

namespace nxtloop::protocol {
namespace {

using testing::Bytes;

struct Pair {
  UniqueFd link_end;
  UniqueFd peer_end;
};

Pair socket_pair() {
  int fds[2] = {-1, -1};
  EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds), 0);
  return {UniqueFd{fds[0]}, UniqueFd{fds[1]}};
}

Bytes read_some(int fd, std::size_t n) {
  Bytes out(n);
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd, out.data() + got, n - got);
    if (r <= 0) break;
    got += static_cast<std::size_t>(r);
  }
  out.resize(got);
  return out;
}

constexpr Milliseconds kWait{2000};

// A cycle's telegrams without reply, held and released: one write carries every frame,
// each with its own length, in order (the firmware takes them one a 1-ms pass, d_bt.r
// BTReceivedData); a reply waited for afterwards costs one poll and one read.
TEST(RfcommStreamLink, HeldTelegramsLeaveInOneWrite) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  BrickClient client{link};
  client.hold();
  const SetOutputState left{kPortA, 40, 0x03, RegulationMode::Idle, 0, RunState::Running, 0};
  const SetOutputState right{kPortB, -40, 0x03, RegulationMode::Idle, 0, RunState::Running, 0};
  ASSERT_TRUE(client.send(left).ok());
  ASSERT_TRUE(client.send(right).ok());
  EXPECT_EQ(link.calls().writes, 0u);  // nothing yet: gathered
  ASSERT_TRUE(client.release().ok());
  EXPECT_EQ(link.calls().writes, 1u);
  const Bytes got = read_some(b.get(), 2 * 14);
  ASSERT_EQ(got.size(), 28u);
  const Bytes first(got.begin(), got.begin() + 14), second(got.begin() + 14, got.end());
  EXPECT_EQ(first, (Bytes{0x0c, 0x00, 0x80, 0x04, 0x00, 0x28, 0x03, 0x00, 0x00, 0x20, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(second, (Bytes{0x0c, 0x00, 0x80, 0x04, 0x01, 0xd8, 0x03, 0x00, 0x00, 0x20, 0x00, 0x00, 0x00, 0x00}));
  // Not held: each telegram its own write.
  ASSERT_TRUE(client.send(left).ok());
  EXPECT_EQ(link.calls().writes, 2u);
  (void)read_some(b.get(), 14);
  // A reply waited for: poll, then one read for all of it.
  std::thread peer{[fd = b.get()] {
    std::this_thread::sleep_for(std::chrono::milliseconds{20});
    const std::uint8_t reply[] = {0x05, 0x00, 0x02, 0x0b, 0x00, 0x40, 0x1f};
    (void)::write(fd, reply, sizeof reply);
  }};
  const auto polls = link.calls().polls, reads = link.calls().reads;
  auto battery = client.get_battery_level();
  peer.join();
  ASSERT_TRUE(battery.ok()) << battery.error().message();
  EXPECT_EQ(link.calls().reads - reads, 1u);
  EXPECT_GE(link.calls().polls - polls, 1u);
}

TEST(RfcommStreamLink, SendPrefixesTheLength) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  ASSERT_TRUE(link.send(Bytes{0x00, 0x0b}, kWait).ok());
  EXPECT_EQ(read_some(b.get(), 4), (Bytes{0x02, 0x00, 0x00, 0x0b}));
}

TEST(RfcommStreamLink, ReceiveAssemblesAReplyThatArrivesInPieces) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  const int peer = b.get();
  testing::write_all(peer, Bytes{0x05});
  std::thread late{[peer] {
    std::this_thread::sleep_for(std::chrono::milliseconds{20});
    testing::write_all(peer, Bytes{0x00, 0x02, 0x0b});
    std::this_thread::sleep_for(std::chrono::milliseconds{20});
    testing::write_all(peer, Bytes{0x00, 0x28, 0x23});
  }};
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = link.receive(buf, kWait);
  late.join();
  ASSERT_TRUE(n.ok()) << n.error().message();
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n)),
            (Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}));
}

TEST(RfcommStreamLink, ReceiveSplitsTwoRepliesWrittenAtOnce) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  testing::write_all(b.get(), Bytes{0x03, 0x00, 0x02, 0x04, 0x00, 0x04, 0x00, 0x02, 0x0e, 0x00, 0x07});
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  ASSERT_EQ(*link.receive(buf, kWait), 3u);
  ASSERT_EQ(*link.receive(buf, kWait), 4u);
  EXPECT_EQ(buf[3], 0x07);
}

TEST(RfcommStreamLink, SilenceIsATimeout) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = link.receive(buf, Milliseconds{10});
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.error().code, Errc::Timeout);
}

TEST(RfcommStreamLink, APeerThatClosesIsADisconnect) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  b.reset();
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  EXPECT_EQ(link.receive(buf, kWait).error().code, Errc::Disconnected);
  EXPECT_EQ(link.send(Bytes{0x00, 0x0b}, kWait).error().code, Errc::Disconnected);
}

TEST(RfcommStreamLink, ABadLengthPrefixIsAFramingError) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  testing::write_all(b.get(), Bytes{0x50, 0x00, 0x02});
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = link.receive(buf, kWait);
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.error().code, Errc::BadFrameLength);
  EXPECT_EQ(n.error().actual, 0x50);
}

TEST(RfcommStreamLink, CarriesABrickClientConversation) {
  auto [a, b] = socket_pair();
  StreamLink link{std::move(a), "bt:00:16:53:0A:0B:0C"};
  testing::StreamPeer peer{std::move(b), [](std::span<const std::uint8_t> req) -> std::vector<Bytes> {
                             if (req[1] == 0x0b) return {Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}};
                             return {};
                           }};
  BrickClient client{link};
  auto battery = client.get_battery_level();
  ASSERT_TRUE(battery.ok()) << battery.error().message();
  EXPECT_EQ(battery->millivolts, 9000);
}

TEST(RfcommLink, NoBluetoothStackIsAClearError) {
  const int probe = ::socket(AF_BLUETOOTH, SOCK_STREAM, BTPROTO_RFCOMM);
  if (probe >= 0) {
    ::close(probe);
    GTEST_SKIP() << "this machine has Bluetooth; the missing-stack path cannot be shown here";
  }
  auto link = open_rfcomm("00:16:53:0A:0B:0C", Milliseconds{100});
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.error().code, Errc::NotSupported);
  EXPECT_EQ(link.error().sys_code, EAFNOSUPPORT);
  EXPECT_NE(link.error().message().find("Bluetooth is not available on this machine"), std::string::npos);
}

// The kernel played by the test: its adapters, and a socketpair for the RFCOMM socket.
class FakeBluetooth final : public BluetoothSystem {
 public:
  std::vector<BluetoothAdapter> list{{"hci0", "00:1A:7D:DA:71:01", true},
                                     {"hci1", "00:1A:7D:DA:71:02", true},
                                     {"hci2", "00:1A:7D:DA:71:03", false}};
  std::vector<std::string> calls;  // in order: "socket", "bind ADDRESS", "connect ADDRESS"
  int bind_errno = 0;
  UniqueFd peer;
  int rfcomm_socket() override {
    calls.push_back("socket");
    auto [a, b] = socket_pair();
    peer = std::move(b);
    return a.release();
  }
  int bind(int, const std::string& address) override {
    calls.push_back("bind " + address);
    if (bind_errno != 0) {
      errno = bind_errno;
      return -1;
    }
    return 0;
  }
  Result<void> connect(const UniqueFd&, const std::string& address, Milliseconds) override {
    calls.push_back("connect " + address);
    return {};
  }
  Result<std::vector<BluetoothAdapter>> adapters() override { return list; }
};

TEST(RfcommLink, ANamedAdapterIsBoundBeforeTheConnection) {
  FakeBluetooth bt;
  auto link = open_rfcomm("00:16:53:0A:0B:0C", "hci1", Milliseconds{100}, bt);
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ(bt.calls, (std::vector<std::string>{"socket", "bind 00:1A:7D:DA:71:02", "connect 00:16:53:0A:0B:0C"}));
  EXPECT_EQ((*link)->name(), "bt:hci1/00:16:53:0A:0B:0C");
  // The socket is the link's: a telegram written reaches the far end, framed.
  BrickClient client{**link};
  ASSERT_TRUE(client.send(KeepAlive{}).ok());
  EXPECT_EQ(read_some(bt.peer.get(), 4), (Bytes{0x02, 0x00, 0x80, 0x0D}));
}

TEST(RfcommLink, AnAdapterByItsAddressNeedsNoList) {
  FakeBluetooth bt;
  bt.list.clear();
  auto link = open_rfcomm("00:16:53:0A:0B:0C", "00:1A:7D:DA:71:09", Milliseconds{100}, bt);
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ(bt.calls, (std::vector<std::string>{"socket", "bind 00:1A:7D:DA:71:09", "connect 00:16:53:0A:0B:0C"}));
}

TEST(RfcommLink, NoAdapterNamedMeansNoBind) {
  FakeBluetooth bt;
  auto link = open_rfcomm("00:16:53:0A:0B:0C", "", Milliseconds{100}, bt);
  ASSERT_TRUE(link.ok()) << link.error().message();
  EXPECT_EQ(bt.calls, (std::vector<std::string>{"socket", "connect 00:16:53:0A:0B:0C"}));
}

TEST(RfcommLink, AnAdapterThatIsAbsentDownOrWithoutTheAddressIsAClearError) {
  FakeBluetooth bt;
  auto absent = open_rfcomm("00:16:53:0A:0B:0C", "hci7", Milliseconds{100}, bt);
  ASSERT_FALSE(absent.ok());
  EXPECT_EQ(absent.error().code, Errc::NoDevice);
  EXPECT_NE(absent.error().message().find("nxtloop adapters"), std::string::npos) << absent.error().message();
  EXPECT_TRUE(bt.calls.empty()) << "no socket before the adapter is known";
  auto down = open_rfcomm("00:16:53:0A:0B:0C", "hci2", Milliseconds{100}, bt);
  ASSERT_FALSE(down.ok());
  EXPECT_NE(down.error().message().find("is down"), std::string::npos) << down.error().message();
  bt.bind_errno = EADDRNOTAVAIL;
  auto unbound = open_rfcomm("00:16:53:0A:0B:0C", "00:1A:7D:DA:71:09", Milliseconds{100}, bt);
  ASSERT_FALSE(unbound.ok());
  EXPECT_EQ(unbound.error().code, Errc::NoDevice);
  EXPECT_EQ(unbound.error().sys_code, EADDRNOTAVAIL);
  EXPECT_EQ(bt.calls.back(), "bind 00:1A:7D:DA:71:09") << "no connect after a failed bind";
}

TEST(RfcommLink, ListingAdaptersWithoutABluetoothStackIsAClearError) {
  const int probe = ::socket(AF_BLUETOOTH, SOCK_RAW, BTPROTO_HCI);
  if (probe >= 0) {
    ::close(probe);
    GTEST_SKIP() << "this machine has Bluetooth; the missing-stack path cannot be shown here";
  }
  auto list = list_bluetooth_adapters();
  ASSERT_FALSE(list.ok());
  EXPECT_EQ(list.error().code, Errc::NotSupported);
  EXPECT_EQ(list.error().sys_code, EAFNOSUPPORT);
  // And a named adapter is looked up in that list: the same clear error.
  auto link = open_rfcomm("00:16:53:0A:0B:0C", "hci1", Milliseconds{100});
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.error().code, Errc::NotSupported);
}

TEST(RfcommLink, RefusesAMalformedAddress) {
  EXPECT_EQ(open_rfcomm("00:16:53", Milliseconds{100}).error().code, Errc::InvalidArgument);
}

}  // namespace
}  // namespace nxtloop::protocol
