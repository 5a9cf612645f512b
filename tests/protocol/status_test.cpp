// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include "protocol/status.hpp"

namespace nxtloop::protocol {
namespace {

TEST(Status, EighteenBytesAreKnown) {
  int known = 0;
  for (int b = 0; b < 256; ++b) known += is_known_status(static_cast<std::uint8_t>(b)) ? 1 : 0;
  EXPECT_EQ(known, 18);
}

TEST(Status, EveryKnownStatusHasANameAndAnActionableMessage) {
  for (int b = 0; b < 256; ++b) {
    const Status s{static_cast<std::uint8_t>(b)};
    if (!is_known_status(static_cast<std::uint8_t>(b))) {
      EXPECT_EQ(status_name(s), "UNKNOWN");
      continue;
    }
    EXPECT_NE(status_name(s), "UNKNOWN") << b;
    EXPECT_GT(status_message(s).size(), 7u) << b;
  }
}

TEST(Status, ChannelNotConfiguredSaysWhatToDo) {
  EXPECT_EQ(status_name(Status::ChannelNotConfigured), "CHANNEL_NOT_CONFIGURED");
  EXPECT_NE(status_message(Status::ChannelNotConfigured).find("set the port to LOWSPEED_9V first"),
            std::string_view::npos);
}

}  // namespace
}  // namespace nxtloop::protocol
