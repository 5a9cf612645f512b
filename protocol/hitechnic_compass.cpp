// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/hitechnic_compass.hpp"

#include <algorithm>
#include <array>
#include <cctype>

namespace nxtloop::protocol {
namespace {

std::string trimmed(const LsData& d) {
  std::string s(reinterpret_cast<const char*>(d.data.data.data()), d.data.size);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

bool iequals(std::string_view a, std::string_view b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end(), [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
  });
}

}  // namespace

namespace {
Result<int> parse_heading(const LsData& d) {
  if (d.data.size != 2) {
    Error e = make_error(Errc::BadField, "the I2C read returned another byte count than asked");
    e.opcode = static_cast<std::uint8_t>(Opcode::LsRead);
    e.expected = 2;
    e.actual = d.data.size;
    return e;
  }
  const int heading = 2 * d.data.data[0] + d.data.data[1];
  if (heading > 359) {
    Error e = make_error(Errc::BadField, "the compass reported a heading over 359 degrees");
    e.actual = heading;
    return e;
  }
  return heading;
}
}  // namespace

HiTechnicCompass::HiTechnicCompass(BrickClient& client, Clock& clock, CompassOptions options)
    : client_(client), clock_(clock), options_(options) {}

Result<void> HiTechnicCompass::set_up() {
  if (auto r = client_.set_input_mode(options_.port, SensorType::LowSpeed9V, sensor_mode::kRaw); !r) {
    return r.error();
  }
  clock_.sleep_for(options_.settle);
  // Flush whatever the port held; a brick answers 0xE0 or stale data here, and that is fine.
  if (auto status = client_.ls_get_status(options_.port);
      !status && status.error().code != Errc::BrickStatus) {
    return status.error();
  }
  if (auto data = client_.ls_read(options_.port); !data && data.error().code != Errc::BrickStatus) {
    return data.error();
  }
  return {};
}

Result<LsData> HiTechnicCompass::poll_read(std::uint8_t expected_count) {
  const auto deadline = clock_.now() + options_.read_budget;
  polls_ = 0;
  for (;;) {
    ++polls_;
    auto data = client_.ls_read(options_.port);
    if (data) {
      if (data->data.size != expected_count) {
        Error e = make_error(Errc::BadField, "the I2C read returned another byte count than asked");
        e.opcode = static_cast<std::uint8_t>(Opcode::LsRead);
        e.expected = expected_count;
        e.actual = data->data.size;
        return e;
      }
      return data;
    }
    if (!data.error().is_status(Status::PendingCommunication)) return data.error();
    if (polls_ >= options_.max_polls || clock_.now() >= deadline) {
      Error e = make_error(Errc::Timeout, "the I2C transaction stayed pending past its budget");
      e.opcode = static_cast<std::uint8_t>(Opcode::LsRead);
      return e;
    }
    // The bus moves about a byte a millisecond: asking again at once only costs replies.
    clock_.sleep_for(options_.poll_interval);
  }
}

Result<void> HiTechnicCompass::wait_idle() {
  const auto deadline = clock_.now() + options_.read_budget;
  for (int polls = 1;; ++polls) {
    auto status = client_.ls_get_status(options_.port);
    if (status) return {};
    if (!status.error().is_status(Status::PendingCommunication)) return status.error();
    if (polls >= options_.max_polls || clock_.now() >= deadline) {
      Error e = make_error(Errc::Timeout, "the I2C write stayed pending past its budget");
      e.opcode = static_cast<std::uint8_t>(Opcode::LsGetStatus);
      return e;
    }
    clock_.sleep_for(options_.poll_interval);
  }
}

Result<LsData> HiTechnicCompass::read_registers(std::uint8_t first, std::uint8_t count) {
  const std::array<std::uint8_t, 2> tx{hitechnic::kAddress, first};
  if (auto w = client_.ls_write(options_.port, tx, count, ReplyRequest::NotWanted); !w) return w.error();
  return poll_read(count);
}

Result<void> HiTechnicCompass::write_register(std::uint8_t reg, std::uint8_t value) {
  const std::array<std::uint8_t, 3> tx{hitechnic::kAddress, reg, value};
  if (auto w = client_.ls_write(options_.port, tx, 0, ReplyRequest::Wanted); !w) return w.error();
  return wait_idle();
}

Result<CompassIdentity> HiTechnicCompass::identify() {
  CompassIdentity id;
  auto version = read_registers(hitechnic::kVersion, 8);
  if (!version) return version.error();
  auto maker = read_registers(hitechnic::kManufacturer, 8);
  if (!maker) return maker.error();
  auto type = read_registers(hitechnic::kSensorType, 8);
  if (!type) return type.error();
  id.version = trimmed(*version);
  id.manufacturer = trimmed(*maker);
  id.sensor_type = trimmed(*type);
  if (!iequals(id.manufacturer, "HiTechnc")) {
    return make_error(Errc::NotACompass, "the sensor on the port is not made by HiTechnic");
  }
  if (!iequals(id.sensor_type, "Compass")) {
    return make_error(Errc::NotACompass, "the HiTechnic sensor on the port is not a compass");
  }
  return id;
}

Result<void> HiTechnicCompass::request_heading() {
  const std::array<std::uint8_t, 2> tx{hitechnic::kAddress, hitechnic::kHeadingHalf};
  return client_.ls_write(options_.port, tx, 2, ReplyRequest::NotWanted);
}

Result<int> HiTechnicCompass::poll_heading() {
  auto data = poll_read(2);
  if (!data) return data.error();
  return parse_heading(*data);
}


Result<int> HiTechnicCompass::heading_from(const Result<LsData>& first_read) {
  if (first_read) {
    polls_ = 1;
    return parse_heading(*first_read);
  }
  if (!first_read.error().is_status(Status::PendingCommunication)) return first_read.error();
  clock_.sleep_for(options_.poll_interval);
  auto more = poll_heading();
  polls_ += 1;
  return more;
}

Result<int> HiTechnicCompass::read_heading() {
  if (auto r = request_heading(); !r) return r.error();
  return poll_heading();
}

Result<void> HiTechnicCompass::start_calibration() {
  return write_register(hitechnic::kMode, hitechnic::kModeCalibrate);
}

Result<void> HiTechnicCompass::stop_calibration() {
  if (auto w = write_register(hitechnic::kMode, hitechnic::kModeMeasure); !w) return w.error();
  auto mode = read_registers(hitechnic::kMode, 1);
  if (!mode) return mode.error();
  if (mode->data.data[0] == hitechnic::kModeCalibrationFailed) {
    return make_error(Errc::CalibrationFailed,
                         "turn the robot slowly and evenly through at least one and a half turns, "
                         "away from metal and motors, then try again");
  }
  return {};
}

}  // namespace nxtloop::protocol
