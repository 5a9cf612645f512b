// SPDX-License-Identifier: GPL-3.0-or-later
// Faults the emulated brick can be told to show, so that clients' error paths are tested:
// fixed rates for a whole link (FaultPlan), or a campaign of episodes drawn at random, each
// a class of fault for a few seconds (FaultCampaign: the fault campaign of issue 16).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "protocol/clock.hpp"

namespace nxtloop::sim {

enum class FaultKind : std::uint8_t { Drop, DelaySpike, Corrupt, I2cErrors, BatterySag, Sleep };
inline constexpr FaultKind kFaultKinds[] = {FaultKind::Drop,      FaultKind::DelaySpike, FaultKind::Corrupt,
                                            FaultKind::I2cErrors, FaultKind::BatterySag, FaultKind::Sleep};
const char* to_string(FaultKind k);

struct FaultEpisode {
  FaultKind kind = FaultKind::Drop;
  protocol::Clock::time_point begin{}, end{};
  // DelaySpike: ms added to half the replies; Corrupt: share of replies with a flipped bit;
  // I2cErrors: share of I2C transactions failing; BatterySag: mV lost a second. Drop: the
  // link is down (every connection dropped) until the end; Sleep: the brick falls asleep
  // at the start (a real one then waits for its button; the emulator's next connection
  // finds a fresh brick).
  double magnitude = 0.0;
};

class FaultCampaign {
 public:
  // Episodes from `start` for `horizon_s`: gaps drawn exponential with mean mean_gap_s,
  // durations uniform in 1 to 5 s, classes uniform, magnitudes uniform in their ranges.
  FaultCampaign(std::uint64_t seed, protocol::Clock::time_point start, double mean_gap_s, double horizon_s);
  // The episode in force at t, or nullptr.
  const FaultEpisode* at(protocol::Clock::time_point t) const;
  // The emulator acted on it (a link dropped, a reply delayed, a transaction failed...).
  void mark_applied(const FaultEpisode& e) noexcept;
  struct Entry {
    FaultEpisode episode;
    bool applied;
  };
  // Every episode begun by `now`, in order (from any thread).
  std::vector<Entry> begun(protocol::Clock::time_point now) const;
  std::size_t size() const noexcept { return episodes_.size(); }

 private:
  std::vector<FaultEpisode> episodes_;
  std::unique_ptr<std::atomic<bool>[]> applied_;
};

struct FaultPlan {
  std::uint64_t drop_after_telegrams = 0;  // the link dies after this many (0: never)
  double drop_after_s = 0.0;               // or after this long (0: never)
  double delay_spike_rate = 0.0;           // share of replies delayed by delay_spike_ms more
  double delay_spike_ms = 0.0;
  double corrupt_rate = 0.0;     // share of replies with one byte flipped
  // Share of replies lost after the brick executed the command, as when the brick's
  // Bluetooth UART has no free DMA slot (d_bt.r): an LSREAD's bytes are gone all the same.
  double reply_loss_rate = 0.0;
  double i2c_error_rate = 0.0;   // share of I2C transactions ending in a bus error
  double battery_sag_mv_per_s = 0.0;
  double sleep_after_s = 0.0;    // overrides the sleep timer (0: the robot's own)
  // Episodes on the link's clock, shared by every connection to the robot (a reconnection
  // inside a Drop episode is dropped again).
  std::shared_ptr<FaultCampaign> campaign;
};

}  // namespace nxtloop::sim
