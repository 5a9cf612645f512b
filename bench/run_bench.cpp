// SPDX-License-Identifier: GPL-3.0-or-later
// The control cycle of both experiments: host CPU per cycle with the emulator excluded
// (a link that answers instantly from canned replies), and the cycle rate each experiment
// reaches over the emulator's usb and bt latency models (simulated clock, so the figure is
// the link's, not this machine's).
#include <benchmark/benchmark.h>

#include "daemon/loop/experiment.hpp"
#include "daemon/loop/run_loop.hpp"
#include "protocol/codec.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::daemon {
namespace {

using namespace protocol;

// Answers every reply-wanted command at once: motors that advance 5 degrees a cycle, a
// compass whose transaction is always done, an ack for the rest.
class InstantBrick final : public Link {
 public:
  Result<void> send(std::span<const std::uint8_t> t, Milliseconds) override {
    if (t[1] == static_cast<std::uint8_t>(Opcode::LsWrite) && t.size() >= 7) rx_ = t[4], reg_ = t[6];
    if (t[0] & kNoReplyBit) return {};
    auto& r = queue_[(head_ + count_++) % queue_.size()];
    switch (static_cast<Opcode>(t[1])) {
      case Opcode::GetOutputState:
        tacho_ += 5;
        r.size = *encode_reply<GetOutputState>(
            OutputState{t[2], 50, 1, RegulationMode::Idle, 0, RunState::Running, 0, tacho_, tacho_, tacho_ * (t[2] ? 1 : -1)},
            Status::Success, r.bytes);
        break;
      case Opcode::ReadIoMap: {
        // The output module's records from offset 0 (c_output.iom): A's and B's counters.
        tacho_ += 5;
        IoMapData m;
        m.module_id = kOutputModuleId;
        m.data.size = static_cast<std::uint8_t>(std::min<std::size_t>(t[8] | (t[9] << 8), m.data.kCapacity));
        for (int port = 0; port < 2; ++port) {
          const std::int32_t counts[3] = {tacho_, tacho_, tacho_ * (port ? 1 : -1)};
          for (int c = 0; c < 3; ++c) {
            for (int b = 0; b < 4; ++b) {
              const std::size_t at = port * kOutputRecordSize + c * 4 + b;
              if (at < m.data.size) m.data.data[at] = static_cast<std::uint8_t>(counts[c] >> (8 * b));
            }
          }
        }
        r.size = *encode_reply<ReadIoMap>(m, Status::Success, r.bytes);
        break;
      }
      case Opcode::LsRead: {
        LsData d;
        d.data.size = rx_;
        for (std::uint8_t i = 0; i < rx_; ++i) d.data.data[i] = registers_[(reg_ + i) & 0xFF];
        r.size = *encode_reply<LsRead>(d, Status::Success, r.bytes);
        break;
      }
      case Opcode::LsGetStatus:
        r.size = *encode_reply<LsGetStatus>(LsStatus{rx_}, Status::Success, r.bytes);
        break;
      case Opcode::KeepAlive:
        r.size = *encode_reply<KeepAlive>(SleepTimeLimit{600000}, Status::Success, r.bytes);
        break;
      default:
        r.size = *encode_status_reply(t[1], Status::Success, r.bytes);
    }
    return {};
  }
  Result<std::size_t> receive(std::span<std::uint8_t> out, Milliseconds) override {
    if (count_ == 0) return make_error(Errc::Timeout);
    const auto& r = queue_[head_];
    std::copy_n(r.bytes.begin(), r.size, out.begin());
    head_ = (head_ + 1) % queue_.size();
    --count_;
    return r.size;
  }
  const std::string& name() const override { return name_; }

 private:
  struct Reply {
    std::array<std::uint8_t, kMaxTelegramSize> bytes{};
    std::size_t size = 0;
  };
  std::array<Reply, 16> queue_{};
  std::size_t head_ = 0, count_ = 0;
  std::int32_t tacho_ = 0;
  std::uint8_t rx_ = 0, reg_ = 0;
  std::array<std::uint8_t, 256> registers_ = [] {
    std::array<std::uint8_t, 256> r{};
    const char* strings = "\xfdV1.23  HiTechncCompass ";
    for (int i = 0; i < 24; ++i) r[i] = static_cast<std::uint8_t>(strings[i]);
    r[0x42] = 45, r[0x43] = 1;
    return r;
  }();
  std::string name_ = "instant";
};

ExperimentConfig config(ExperimentKind kind, HeadingSource source = HeadingSource::Odometry) {
  ExperimentConfig c;
  c.kind = kind;
  c.heading_source = source;
  c.waypoints = {{1000, 1000}};  // never reached
  c.max_cycles = 0;
  return c;
}

void cycle_cpu(benchmark::State& state, ExperimentConfig cfg) {
  InstantBrick link;
  sim::SimClock clock;
  BrickClient client{link};
  Experiment e{client, clock, cfg};
  if (!e.set_up()) state.SkipWithError("set-up failed");
  TelemetryRow row;
  std::uint64_t k = 0;
  for (auto _ : state) {
    auto r = e.cycle(k++, row);
    benchmark::DoNotOptimize(row);
    if (!r) state.SkipWithError("cycle failed");
  }
  state.counters["replies_per_cycle"] = row.replies;
}

void BM_CycleCpuOrientation(benchmark::State& s) { cycle_cpu(s, config(ExperimentKind::Orientation)); }
void BM_CycleCpuPath(benchmark::State& s) { cycle_cpu(s, config(ExperimentKind::Path)); }
void BM_CycleCpuPathFused(benchmark::State& s) { cycle_cpu(s, config(ExperimentKind::Path, HeadingSource::Fused)); }
BENCHMARK(BM_CycleCpuOrientation);
BENCHMARK(BM_CycleCpuPath);
BENCHMARK(BM_CycleCpuPathFused);

// The rate a link allows: the loop asks for 1000 Hz, more than any link gives, so each
// cycle starts as soon as the last has ended; cycles per simulated second, from the first
// cycle to the last, is the answer.
void reachable_rate(benchmark::State& state, ExperimentConfig cfg, sim::LinkLatency latency) {
  cfg.rate_auto = false;  // ask for 1000 Hz: the overrun policy then runs each cycle at once
  if (cfg.mode != LinkMode::Helper) {
    cfg.mode = LinkMode::Direct;
    cfg.rate_hz = 1000;
  }
  cfg.max_cycles = 1000;
  double busy = 0, replies = 0, rate = 0;
  for (auto _ : state) {
    sim::SimClock clock;
    sim::InProcessBrickOptions o;
    o.latency = latency;
    sim::InProcessBrick emu{o, clock};
    BrickClient client{emu.link()};
    Experiment e{client, clock, cfg};
    auto writer = TelemetryWriter::open("", {});
    std::atomic<int> stop{0};
    auto report = run_experiment(e, clock, **writer, stop);
    if (!report.ok) state.SkipWithError(report.failure.c_str());
    const auto& rows = (*writer)->finish();
    // Cycles a second from the cycles' own times: set-up (the probe, an upload of the
    // helper) left out.
    rate = rows.size() > 1 ? static_cast<double>(rows.size() - 1) / (rows.back().t_s - rows.front().t_s) : 0.0;
    busy = replies = 0;
    for (const auto& r : rows) busy += r.busy_ms, replies += r.replies;
    busy /= static_cast<double>(rows.size());
    replies /= static_cast<double>(rows.size());
  }
  state.counters["busy_ms"] = busy;
  state.counters["cycles_per_s"] = rate;
  state.counters["replies_per_cycle"] = replies;
}

void BM_RateOrientationUsb(benchmark::State& s) { reachable_rate(s, config(ExperimentKind::Orientation), sim::LinkLatency::usb()); }
void BM_RateOrientationBt(benchmark::State& s) { reachable_rate(s, config(ExperimentKind::Orientation), sim::LinkLatency::bluetooth()); }
void BM_RatePathUsb(benchmark::State& s) { reachable_rate(s, config(ExperimentKind::Path), sim::LinkLatency::usb()); }
void BM_RatePathBt(benchmark::State& s) { reachable_rate(s, config(ExperimentKind::Path), sim::LinkLatency::bluetooth()); }
void BM_RatePathFusedUsb(benchmark::State& s) {
  reachable_rate(s, config(ExperimentKind::Path, HeadingSource::Fused), sim::LinkLatency::usb());
}
void BM_RatePathFusedBt(benchmark::State& s) {
  reachable_rate(s, config(ExperimentKind::Path, HeadingSource::Fused), sim::LinkLatency::bluetooth());
}
// The same with the brick helper (protocol/helper/CONTRACT.md) on the same link models:
// over the Bluetooth model the brick pushes a sample each period and the cycle sends its
// command without reply; the helper's fastest period is 5 ms (200 Hz). Over USB the brick
// cannot push: one MESSAGEREAD a cycle.
ExperimentConfig helper_config(ExperimentKind kind, double rate_hz) {
  auto c = config(kind);
  c.mode = LinkMode::Helper;
  c.rate_hz = rate_hz;
  auto rxe = load_helper_file();
  if (rxe) c.helper_rxe = std::move(*rxe);
  return c;
}
void BM_RatePathBtHelper(benchmark::State& s) {
  reachable_rate(s, helper_config(ExperimentKind::Path, 200), sim::LinkLatency::bluetooth());
}
void BM_RateOrientationBtHelper(benchmark::State& s) {
  reachable_rate(s, helper_config(ExperimentKind::Orientation, 200), sim::LinkLatency::bluetooth());
}
void BM_RatePathUsbHelper(benchmark::State& s) {
  reachable_rate(s, helper_config(ExperimentKind::Path, 1000), sim::LinkLatency::usb());
}
BENCHMARK(BM_RatePathBtHelper)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RateOrientationBtHelper)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RatePathUsbHelper)->Iterations(1)->Unit(benchmark::kMillisecond);

BENCHMARK(BM_RateOrientationUsb)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RateOrientationBt)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RatePathUsb)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RatePathBt)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RatePathFusedUsb)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RatePathFusedBt)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nxtloop::daemon
