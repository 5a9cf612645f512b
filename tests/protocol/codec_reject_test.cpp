// SPDX-License-Identifier: GPL-3.0-or-later
// The decoders reject every malformed telegram with the error that names what is wrong.
#include <gtest/gtest.h>

#include <vector>

#include "protocol/codec.hpp"

namespace nxtloop::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes battery_reply() { return {0x02, 0x0b, 0x00, 0x28, 0x23}; }

TEST(ReplyDecoder, RejectsAnEmptyTelegram) {
  EXPECT_EQ(decode_reply<GetBatteryLevel>(Bytes{}).error().code, Errc::Empty);
}

TEST(ReplyDecoder, RejectsATruncatedReply) {
  auto r = decode_reply<GetBatteryLevel>(Bytes{0x02, 0x0b, 0x00, 0x28});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::WrongLength);
  EXPECT_EQ(r.error().expected, 5);
  EXPECT_EQ(r.error().actual, 4);
  EXPECT_EQ(r.error().message(), "GETBATTERYLEVEL: wrong reply length (4 bytes, expected 5)");
  EXPECT_EQ(decode_reply<GetBatteryLevel>(Bytes{0x02, 0x0b}).error().code, Errc::Truncated);
}

TEST(ReplyDecoder, RejectsAnOverLongReply) {
  auto bytes = battery_reply();
  bytes.push_back(0x00);
  EXPECT_EQ(decode_reply<GetBatteryLevel>(bytes).error().code, Errc::WrongLength);
  EXPECT_EQ(decode_reply<GetBatteryLevel>(Bytes(65, 0x02)).error().code, Errc::TooLong);
}

TEST(ReplyDecoder, RejectsAWrongTypeByte) {
  auto bytes = battery_reply();
  for (std::uint8_t type : {0x00, 0x01, 0x80, 0x81, 0x03, 0xFF}) {
    bytes[0] = type;
    auto r = decode_reply<GetBatteryLevel>(bytes);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::WrongType);
    EXPECT_EQ(r.error().actual, type);
  }
}

TEST(ReplyDecoder, RejectsAReplyToAnotherCommand) {
  auto r = decode_reply<KeepAlive>(battery_reply());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::WrongOpcode);
  EXPECT_EQ(r.error().message(),
            "KEEPALIVE: reply to opcode 0x0B (GETBATTERYLEVEL) where 0x0D was expected");
}

TEST(ReplyDecoder, RejectsAnUnknownStatusByte) {
  auto bytes = battery_reply();
  for (int status = 0; status < 256; ++status) {
    if (is_known_status(static_cast<std::uint8_t>(status))) continue;
    bytes[2] = static_cast<std::uint8_t>(status);
    auto r = decode_reply<GetBatteryLevel>(bytes);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::UnknownStatus) << status;
  }
}

TEST(ReplyDecoder, ReportsAFailureStatusWhateverTheLength) {
  auto r = decode_reply<LsRead>(Bytes{0x02, 0x10, 0x20});
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(r.error().is_status(Status::PendingCommunication));
  Bytes full(20, 0x00);
  full[0] = 0x02, full[1] = 0x10, full[2] = 0xE0;
  auto e = decode_reply<LsRead>(full);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().message(),
            "LSREAD: brick answered 0xE0 CHANNEL_NOT_CONFIGURED: channel not configured or busy: "
            "set the port to LOWSPEED_9V first, or wait for the previous I2C transaction to finish");
}

TEST(ReplyDecoder, RejectsAByteCountLargerThanItsBuffer) {
  Bytes bytes(20, 0x00);
  bytes[0] = 0x02, bytes[1] = 0x10, bytes[3] = 17;
  auto r = decode_reply<LsRead>(bytes);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::BadField);
}

TEST(CommandDecoder, RejectsTruncatedAndOverLongCommands) {
  EXPECT_EQ(decode_command(Bytes{}).error().code, Errc::Empty);
  EXPECT_EQ(decode_command(Bytes{0x00}).error().code, Errc::Truncated);
  EXPECT_EQ(decode_command(Bytes{0x00, 0x06}).error().code, Errc::Truncated);
  EXPECT_EQ(decode_command(Bytes{0x00, 0x06, 0x01, 0x00}).error().code, Errc::TooLong);
  EXPECT_EQ(decode_command(Bytes(65, 0x00)).error().code, Errc::TooLong);
  // LSWRITE announcing 3 bytes and carrying 2.
  EXPECT_EQ(decode_command(Bytes{0x80, 0x0f, 0x00, 0x03, 0x02, 0x02, 0x42}).error().code, Errc::Truncated);
  // LSWRITE announcing 17 bytes.
  EXPECT_EQ(decode_command(Bytes{0x80, 0x0f, 0x00, 0x11, 0x02, 0x02, 0x42}).error().code, Errc::BadField);
}

TEST(CommandDecoder, RejectsUnknownTypesAndOpcodes) {
  EXPECT_EQ(decode_command(Bytes{0x02, 0x0b}).error().code, Errc::WrongType);
  EXPECT_EQ(decode_command(Bytes{0x00, 0x12}).error().code, Errc::UnknownOpcode);
  EXPECT_EQ(decode_command(Bytes{0x00, 0x88}).error().code, Errc::UnknownOpcode);  // system opcode as direct
  EXPECT_EQ(decode_command(Bytes{0x01, 0x0b}).error().code, Errc::UnknownOpcode);  // direct opcode as system
  EXPECT_TRUE(decode_command(Bytes{0x81, 0x9b}).ok());
}

}  // namespace
}  // namespace nxtloop::protocol
