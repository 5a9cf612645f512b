// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/fault_plan.hpp"

#include <algorithm>
#include <random>

namespace nxtloop::sim {

const char* to_string(FaultKind k) {
  switch (k) {
    case FaultKind::Drop: return "drop";
    case FaultKind::DelaySpike: return "delay_spike";
    case FaultKind::Corrupt: return "corrupt";
    case FaultKind::I2cErrors: return "i2c_errors";
    case FaultKind::BatterySag: return "battery_sag";
    case FaultKind::Sleep: return "sleep";
  }
  return "unknown";
}

FaultCampaign::FaultCampaign(std::uint64_t seed, protocol::Clock::time_point start, double mean_gap_s,
                             double horizon_s) {
  std::mt19937_64 rng{seed ^ 0xFA017C0DEull};
  std::exponential_distribution<double> gap{1.0 / mean_gap_s};
  std::uniform_real_distribution<double> duration{1.0, 5.0}, unit{0.0, 1.0};
  std::uniform_int_distribution<std::size_t> kind{0, std::size(kFaultKinds) - 1};
  const auto secs = [](double s) {
    return std::chrono::duration_cast<protocol::Clock::duration>(std::chrono::duration<double>(s));
  };
  double t = gap(rng);
  while (t < horizon_s) {
    FaultEpisode e;
    e.kind = kFaultKinds[kind(rng)];
    const double d = duration(rng);
    e.begin = start + secs(t);
    e.end = start + secs(t + d);
    const double u = unit(rng);
    switch (e.kind) {
      case FaultKind::DelaySpike: e.magnitude = 200.0 + 1300.0 * u; break;  // ms: up to past the client's 1 s timeout
      case FaultKind::Corrupt: e.magnitude = 0.05 + 0.25 * u; break;
      case FaultKind::I2cErrors: e.magnitude = 0.3 + 0.7 * u; break;
      case FaultKind::BatterySag: e.magnitude = 20.0 + 40.0 * u; break;  // mV/s: at most 300 mV an episode
      default: break;
    }
    episodes_.push_back(e);
    t += d + gap(rng);
  }
  applied_ = std::make_unique<std::atomic<bool>[]>(episodes_.size());
}

const FaultEpisode* FaultCampaign::at(protocol::Clock::time_point t) const {
  // The last episode begun by t, if it has not ended.
  auto it = std::upper_bound(episodes_.begin(), episodes_.end(), t,
                             [](protocol::Clock::time_point v, const FaultEpisode& e) { return v < e.begin; });
  if (it == episodes_.begin()) return nullptr;
  --it;
  return t < it->end ? &*it : nullptr;
}

void FaultCampaign::mark_applied(const FaultEpisode& e) noexcept {
  applied_[static_cast<std::size_t>(&e - episodes_.data())].store(true, std::memory_order_relaxed);
}

std::vector<FaultCampaign::Entry> FaultCampaign::begun(protocol::Clock::time_point now) const {
  std::vector<Entry> out;
  for (std::size_t i = 0; i < episodes_.size() && episodes_[i].begin <= now; ++i) {
    out.push_back({episodes_[i], applied_[i].load(std::memory_order_relaxed)});
  }
  return out;
}

}  // namespace nxtloop::sim
