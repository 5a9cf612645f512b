// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/hitechnic_compass_model.hpp"

#include <cmath>
#include <string_view>

namespace nxtloop::sim {
namespace {
void put(std::array<std::uint8_t, 256>& r, std::uint8_t at, std::string_view eight) {
  for (std::size_t i = 0; i < 8; ++i) r[at + i] = static_cast<std::uint8_t>(i < eight.size() ? eight[i] : ' ');
}
double wrap180(double d) {
  d = std::fmod(d + 180.0, 360.0);
  if (d < 0) d += 360.0;
  return d - 180.0;
}
}  // namespace

HiTechnicCompassModel::HiTechnicCompassModel() {
  put(registers_, 0x00, "\xfdV1.23  ");
  put(registers_, 0x08, "HiTechnc");
  put(registers_, 0x10, "Compass ");
}

void HiTechnicCompassModel::sample(double heading_deg, double noise_deg, std::mt19937_64& rng) {
  if (calibrating_) calibration_turned_deg_ += std::abs(wrap180(heading_deg - last_heading_));
  last_heading_ = heading_deg;
  double h = heading_deg;
  if (noise_deg > 0) h += std::normal_distribution<double>{0.0, noise_deg}(rng);
  long whole = std::lround(h) % 360;
  if (whole < 0) whole += 360;
  registers_[0x42] = static_cast<std::uint8_t>(whole / 2);
  registers_[0x43] = static_cast<std::uint8_t>(whole % 2);
  registers_[0x44] = static_cast<std::uint8_t>(whole & 0xFF);
  registers_[0x45] = static_cast<std::uint8_t>(whole >> 8);
}

protocol::ByteBuffer<16> HiTechnicCompassModel::read(std::uint8_t reg, std::uint8_t count) const {
  protocol::ByteBuffer<16> out;
  out.size = count;
  for (std::uint8_t i = 0; i < count && i < 16; ++i) out.data[i] = registers_[(reg + i) & 0xFF];
  return out;
}

void HiTechnicCompassModel::write(std::uint8_t reg, std::span<const std::uint8_t> bytes, double heading_deg) {
  // Only the mode register is writable on the sensor.
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    if (((reg + i) & 0xFF) != 0x41) continue;
    const std::uint8_t v = bytes[i];
    if (v == 0x43) {
      calibrating_ = true;
      calibration_turned_deg_ = 0.0;
      last_heading_ = heading_deg;
      registers_[0x41] = 0x43;
    } else if (v == 0x00) {
      const bool failed = calibrating_ && calibration_turned_deg_ < 540.0;
      calibrating_ = false;
      registers_[0x41] = failed ? 0x02 : 0x00;
    }
  }
}

}  // namespace nxtloop::sim
