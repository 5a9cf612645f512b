// SPDX-License-Identifier: GPL-3.0-or-later
#include "tests/support/fake_i2c_brick.hpp"

#include <algorithm>

namespace nxtloop::testing {

using namespace protocol;

namespace {

template <class Cmd>
Bytes reply(const typename Cmd::Reply& r, Status status = Status::Success) {
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  auto n = encode_reply<Cmd>(r, status, buf);
  return {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n)};
}

}  // namespace

FakeI2cBrick FakeI2cBrick::compass(int heading_deg) {
  FakeI2cBrick b;
  b.set_string(0x00, "\xfdV1.23  ");
  b.set_string(0x08, "HiTechnc");
  b.set_string(0x10, "Compass ");
  b.set_heading(heading_deg);
  return b;
}

void FakeI2cBrick::set_heading(int heading_deg) {
  registers[0x42] = static_cast<std::uint8_t>(heading_deg / 2);
  registers[0x43] = static_cast<std::uint8_t>(heading_deg % 2);
  registers[0x44] = static_cast<std::uint8_t>(heading_deg & 0xFF);
  registers[0x45] = static_cast<std::uint8_t>(heading_deg >> 8);
}

void FakeI2cBrick::set_string(std::uint8_t reg, std::string_view eight_chars) {
  for (std::size_t i = 0; i < 8; ++i) {
    registers[reg + i] = i < eight_chars.size() ? static_cast<std::uint8_t>(eight_chars[i]) : 0;
  }
}

std::vector<Bytes> FakeI2cBrick::handle(std::span<const std::uint8_t> request) {
  auto decoded = decode_command(request);
  if (!decoded) return {};
  const bool wanted = decoded->reply == ReplyRequest::Wanted;
  std::vector<Bytes> out;
  const bool configured = port_type == SensorType::LowSpeed9V;
  std::visit(
      [&](const auto& cmd) {
        using Cmd = std::decay_t<decltype(cmd)>;
        if constexpr (std::is_same_v<Cmd, SetInputMode>) {
          if (cmd.port == 0) port_type = cmd.type;
          if (wanted) out.push_back(reply<SetInputMode>({}));
        } else if constexpr (std::is_same_v<Cmd, LsWrite>) {
          ++ls_writes;
          if (!configured) {
            if (wanted) out.push_back(reply<LsWrite>({}, Status::ChannelNotConfigured));
            return;
          }
          const auto tx = cmd.tx.view();
          result = {};
          if (tx[0] == device_address && tx.size() >= 2) {
            const std::uint8_t reg = tx[1];
            for (std::size_t i = 2; i < tx.size(); ++i) registers[(reg + i - 2) & 0xFF] = tx[i];
            if (reg == 0x41 && tx.size() == 3 && tx[2] == 0x00 && calibration_fails) registers[0x41] = 0x02;
            result.size = cmd.rx_length;
            for (std::size_t i = 0; i < cmd.rx_length; ++i) result.data[i] = registers[(reg + i) & 0xFF];
          }
          transaction = true;
          transaction_failed = bus_error || tx[0] != device_address;
          pending_left = pending_answers;
          if (wanted) out.push_back(reply<LsWrite>({}));
        } else if constexpr (std::is_same_v<Cmd, LsRead> || std::is_same_v<Cmd, LsGetStatus>) {
          constexpr bool kRead = std::is_same_v<Cmd, LsRead>;
          ++(kRead ? ls_reads : ls_get_status);
          typename Cmd::Reply r{};
          Status status = Status::Success;
          if (!configured) {
            status = Status::ChannelNotConfigured;
          } else if (transaction && pending_left > 0) {
            --pending_left;
            status = Status::PendingCommunication;
          } else if (transaction && transaction_failed) {
            status = Status::BusError;
            transaction = false;
          } else if (transaction) {
            if constexpr (kRead) {
              r.data = result;
              transaction = false;
            } else {
              r.bytes_ready = result.size;
            }
          }
          out.push_back(reply<Cmd>(r, status));
        } else {
          if (wanted) out.push_back(reply<Cmd>({}, Status::UnknownOpcode));
        }
      },
      decoded->command);
  return out;
}

}  // namespace nxtloop::testing
