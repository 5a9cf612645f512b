// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/info_command.hpp"

#include <fmt/format.h>

#include "daemon/loop/brick_connection.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/hitechnic_compass.hpp"

namespace nxtloop::daemon {
namespace {

std::string printable(std::string_view s) {
  std::string out;
  for (unsigned char c : s) {
    if (c >= 0x20 && c < 0x7F) {
      out.push_back(static_cast<char>(c));
    } else {
      out += fmt::format("\\x{:02x}", c);
    }
  }
  return out;
}

}  // namespace

int run_info(const InfoOptions& options, std::FILE* out, std::FILE* err) {
  auto spec = protocol::parse_brick_spec(options.brick);
  if (!spec) {
    fmt::print(err, "nxtloop: {}\n", spec.error());
    return 2;
  }
  const std::string brick = protocol::to_string(*spec);
  auto fail = [&](const protocol::Error& e) {
    fmt::print(err, "nxtloop: brick {}: {}\n", brick, e.message());
    return 1;
  };
  protocol::SteadyClock clock;
  auto connection = connect_brick(*spec, clock);
  if (!connection) return fail(connection.error());
  protocol::Link& link = connection->link();
  protocol::BrickClient client{link, protocol::ClientOptions{options.timeout, &clock}};

  auto device = client.get_device_info();
  if (!device) return fail(device.error());
  auto firmware = client.get_firmware_version();
  if (!firmware) return fail(firmware.error());
  auto battery = client.get_battery_level();
  if (!battery) return fail(battery.error());

  const auto& a = device->bluetooth_address;
  fmt::print(out, "brick       {}\n", link.name());
  fmt::print(out, "name        {}\n", printable(device->name.view()));
  fmt::print(out, "bluetooth   {:02X}:{:02X}:{:02X}:{:02X}:{:02X}:{:02X}\n", a[0], a[1], a[2], a[3],
             a[4], a[5]);
  fmt::print(out, "protocol    {}.{}\n", firmware->protocol_major, firmware->protocol_minor);
  fmt::print(out, "firmware    {}.{:02}\n", firmware->firmware_major, firmware->firmware_minor);
  fmt::print(out, "battery     {} mV\n", battery->millivolts);
  fmt::print(out, "free flash  {} bytes\n", device->free_flash);

  protocol::HiTechnicCompass compass{client, clock};
  auto report_no_compass = [&](const protocol::Error& e) {
    // A missing compass is a finding, not a failure; a dead link is a failure.
    if (e.code == protocol::Errc::Timeout || e.code == protocol::Errc::Disconnected ||
        e.code == protocol::Errc::IoError) {
      return fail(e);
    }
    fmt::print(out, "compass     none on port 1 ({})\n", e.message());
    return 0;
  };
  if (auto setup = compass.set_up(); !setup) return report_no_compass(setup.error());
  auto id = compass.identify();
  if (!id) return report_no_compass(id.error());
  auto heading = compass.read_heading();
  if (!heading) return report_no_compass(heading.error());
  fmt::print(out, "compass     {} {} {} on port 1, heading {} deg\n", printable(id->manufacturer),
             printable(id->sensor_type), printable(id->version), *heading);
  return 0;
}

}  // namespace nxtloop::daemon
