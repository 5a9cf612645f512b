// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/helper_client.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <fstream>
#include <iterator>

namespace nxtloop::protocol {

namespace {

using namespace std::chrono_literals;

// The firmware's file names are case-insensitive (d_loader.c, firmware audit row 18).
bool same_name(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

std::string lowered(std::string_view s) {
  std::string out{s};
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// A frame read from a mailbox: the program's string may carry its NUL too.
std::span<const std::uint8_t> frame_of(const Message& m) {
  std::span<const std::uint8_t> bytes = m.data.view();
  if (!bytes.empty() && bytes.back() == 0 &&
      (bytes.size() == helper::kSampleFrameSize + 1 || bytes.size() == helper::kHelloFrameSize + 1)) {
    bytes = bytes.first(bytes.size() - 1);
  }
  return bytes;
}

}  // namespace

HelperClient::HelperClient(BrickClient& client, Clock& clock) : client_(client), clock_(clock) {
  client_.set_clock(clock);
}

Result<HelperFiles> HelperClient::inspect() {
  HelperFiles files;
  auto found = client_.find_first("*.rxe");
  if (!found && !found.error().is_status(Status::FileNotFound)) return found.error();
  if (found) {
    const std::uint8_t handle = found->handle;
    for (;;) {
      const std::string name{found->file_name.view()};
      if (same_name(name, helper::kFileName)) {
        files.present = true;
        files.size = found->size;
      } else if (helper::is_helper_file_name(lowered(name))) {
        files.stale.push_back(name);
      }
      found = client_.find_next(handle);
      if (!found) break;
    }
    // FIND NEXT ends with FILE_NOT_FOUND; anything else is a failure to report. The search
    // handle is closed either way (a closed one answers an error we do not need).
    const Error end = found.error();
    (void)client_.close(handle);
    if (!end.is_status(Status::FileNotFound)) return end;
  }
  auto running = client_.get_current_program_name();
  if (running) {
    files.running = std::string{running->file_name.view()};
    if (same_name(files.running, helper::kFileName)) files.running = helper::kFileName;
  } else if (!running.error().is_status(Status::NoActiveProgram)) {
    return running.error();
  }
  auto info = client_.get_device_info();
  if (!info) return info.error();
  files.free_flash = info->free_flash;
  return files;
}

Result<HelperInstall> HelperClient::install(std::span<const std::uint8_t> rxe, const Progress& progress, bool force) {
  HelperInstall out;
  out.bytes = static_cast<std::uint32_t>(rxe.size());
  auto files = inspect();
  if (!files) return files.error();
  const bool current = files->present && files->size == rxe.size() && !force;
  const auto stop_if_running = [&](const std::string& name) -> Result<void> {
    if (!same_name(files->running, name)) return {};
    if (auto s = end(); !s) return s.error();
    files->running.clear();
    return {};
  };
  for (const auto& name : files->stale) {
    if (auto s = stop_if_running(name); !s) return s.error();
    if (auto d = delete_if_present(name); !d) return d.error();
    out.deleted.push_back(name);
  }
  if (current) return out;
  const std::string name{helper::kFileName};
  if (files->present) {
    if (auto s = stop_if_running(name); !s) return s.error();
    if (auto d = delete_if_present(name); !d) return d.error();
    out.deleted.push_back(name);
  }
  auto handle = client_.open_write(name, out.bytes);
  if (!handle) return handle.error();
  std::uint32_t done = 0;
  while (done < out.bytes) {
    const auto chunk = std::min<std::size_t>(kMaxWriteChunk, out.bytes - done);
    auto w = client_.write(handle->handle, rxe.subspan(done, chunk));
    if (!w || w->count != chunk) {
      Error e = w ? make_error(Errc::BadField, "the brick wrote fewer bytes than a WRITE carried") : w.error();
      if (w) e.expected = static_cast<std::int32_t>(chunk), e.actual = w->count;
      (void)client_.close(handle->handle);
      (void)client_.delete_file(name);  // never leave a half-written helper behind
      return e;
    }
    done += static_cast<std::uint32_t>(chunk);
    ++out.telegrams;
    if (progress) progress(done, out.bytes);
  }
  if (auto c = client_.close(handle->handle); !c) {
    (void)client_.delete_file(name);
    return c.error();
  }
  // A file closed short of its size is dropped by the loader with a SUCCESS (c_comm.c
  // CLOSE, d_loader.c): look that it is there, whole.
  auto found = client_.find_first(name);
  if (found) (void)client_.close(found->handle);
  if (!found || found->size != out.bytes) {
    Error e = found ? make_error(Errc::BadField, "the helper file on the brick is not the size uploaded")
                    : found.error();
    if (found) e.expected = static_cast<std::int32_t>(out.bytes), e.actual = static_cast<std::int32_t>(found->size);
    return e;
  }
  out.uploaded = true;
  return out;
}

Result<void> HelperClient::start(Milliseconds wait, bool* reused) {
  if (reused) *reused = false;
  const auto deadline = clock_.now() + wait;
  auto running = client_.get_current_program_name();
  if (running && same_name(running->file_name.view(), helper::kFileName)) {
    if (reused) *reused = true;
    return {};
  }
  if (running) {
    // Another program: stop it. The firmware shows its end screen for 1.5 s and loses a
    // start sent meanwhile (firmware audit row 17), so the start below is repeated.
    if (auto s = end(); !s) return s.error();
  } else if (!running.error().is_status(Status::NoActiveProgram)) {
    return running.error();
  }
  // STARTPROGRAM only asks the UI to run the file (c_cmd.c RC_START_PROGRAM); until the VM
  // runs it, GETCURRENTPROGRAMNAME answers NO_ACTIVE_PROGRAM (firmware audit row 15).
  while (clock_.now() < deadline) {
    if (auto s = client_.start_program(helper::kFileName); !s) return s.error();
    const auto resend_at = std::min(deadline, clock_.now() + 300ms);
    while (clock_.now() < resend_at) {
      clock_.sleep_for(10ms);
      auto name = client_.get_current_program_name();
      if (name && same_name(name->file_name.view(), helper::kFileName)) return {};
      if (name) {
        return make_error(Errc::UnexpectedReply, "the brick runs another program instead of the helper");
      }
      if (!name.error().is_status(Status::NoActiveProgram)) return name.error();
    }
  }
  return make_error(Errc::Timeout, "the brick did not run the helper it was asked to start");
}

Result<void> HelperClient::send_text(const helper::Command& command) {
  std::array<char, 64> text{};
  const auto n = helper::format_command(command, text);
  if (n == 0) return make_error(Errc::InvalidArgument, "a helper command did not fit in a message");
  return client_.send(MessageWrite::text(helper::kCommandInbox, std::string_view{text.data(), n}));
}

Result<helper::Hello> HelperClient::handshake(const helper::HelloCommand& hello, Milliseconds wait) {
  const auto deadline = clock_.now() + wait + Milliseconds{hello.period_ms};
  if (hello.transport == helper::Transport::Stream) client_.discard_frames();
  if (auto s = send_text(hello); !s) return s.error();
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  while (clock_.now() < deadline) {
    std::span<const std::uint8_t> frame;
    if (hello.transport == helper::Transport::Stream) {
      const auto left = std::chrono::duration_cast<Milliseconds>(deadline - clock_.now()) + 1ms;
      auto got = client_.next_frame(buf, left);
      if (!got) {
        if (got.error().code == Errc::Timeout) break;
        return got.error();
      }
      frame = std::span<const std::uint8_t>{buf}.first(*got);
    } else {
      auto m = client_.message_read(helper::kFrameOutbox, helper::kCommandInbox, true);
      if (!m) {
        if (!m.error().is_status(Status::MailboxEmpty)) return m.error();
        clock_.sleep_for(5ms);
        continue;
      }
      const auto bytes = frame_of(*m);
      std::copy(bytes.begin(), bytes.end(), buf.begin());
      frame = std::span<const std::uint8_t>{buf}.first(bytes.size());
    }
    if (helper::frame_kind(frame) != helper::FrameKind::Hello) continue;
    auto h = helper::decode_hello(frame);
    if (!h) {
      ++corrupt_frames_;
      continue;
    }
    if (h->nonce != hello.nonce) continue;  // an answer to an earlier run's hello
    return *h;
  }
  return make_error(Errc::Timeout,
                    "the helper did not answer the hello: the file on the brick is not the version this host speaks");
}

Result<helper::Sample> HelperClient::next_sample(Milliseconds timeout) {
  const auto deadline = clock_.now() + timeout;
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  for (;;) {
    const auto now = clock_.now();
    const auto left = now < deadline ? std::chrono::duration_cast<Milliseconds>(deadline - now) : Milliseconds{0};
    auto got = client_.next_frame(buf, left);
    if (!got) return got.error();
    const auto frame = std::span<const std::uint8_t>{buf}.first(*got);
    // A sample frame (of any length: decode_sample refuses a wrong one); hellos are skipped.
    if (helper::is_frame(frame) && frame.size() >= 2 && frame[1] == static_cast<std::uint8_t>(helper::FrameKind::Sample)) {
      auto s = helper::decode_sample(frame);
      if (s) return *s;
      ++corrupt_frames_;
    }
    if (clock_.now() >= deadline) return make_error(Errc::Timeout, "no helper sample frame in time");
  }
}

Result<std::optional<helper::Sample>> HelperClient::poll_sample() {
  auto m = client_.message_read(helper::kFrameOutbox, helper::kCommandInbox, true);
  if (!m) {
    if (m.error().is_status(Status::MailboxEmpty)) return std::optional<helper::Sample>{};
    return m.error();
  }
  const auto frame = frame_of(*m);
  if (helper::frame_kind(frame) != helper::FrameKind::Sample) return std::optional<helper::Sample>{};
  auto s = helper::decode_sample(frame);
  if (!s) {
    ++corrupt_frames_;
    return s.error();
  }
  return std::optional<helper::Sample>{*s};
}

std::uint16_t HelperClient::next_seq() noexcept {
  if (++seq_ == 0) seq_ = 1;  // 0 is "no command yet" in the frames' ack
  return seq_;
}

Result<void> HelperClient::drive(int left, int right) {
  return send_text(helper::MotorCommand{next_seq(), static_cast<std::int8_t>(std::clamp(left, -100, 100)),
                                        static_cast<std::int8_t>(std::clamp(right, -100, 100))});
}

Result<void> HelperClient::stop(helper::Transport transport, Milliseconds wait) {
  const std::uint16_t stop_seq = next_seq();
  if (auto sent = send_text(helper::StopCommand{stop_seq}); !sent) return sent.error();
  if (transport != helper::Transport::Stream) return {};
  const auto deadline = clock_.now() + wait;
  while (clock_.now() < deadline) {
    auto s = next_sample(std::chrono::duration_cast<Milliseconds>(deadline - clock_.now()) + 1ms);
    if (!s) return s.error();
    if (s->ack == stop_seq) return {};
  }
  return make_error(Errc::Timeout, "no helper frame acknowledged the stop command");
}

Result<void> HelperClient::delete_if_present(const std::string& name) {
  if (auto d = client_.delete_file(name); !d && !d.error().is_status(Status::FileNotFound)) return d.error();
  return {};
}

Result<void> HelperClient::end() {
  auto stopped = client_.stop_program();
  if (!stopped && !stopped.error().is_status(Status::NoActiveProgram)) return stopped.error();
  return {};
}

Result<std::vector<std::string>> HelperClient::remove() {
  auto files = inspect();
  if (!files) return files.error();
  std::vector<std::string> names = files->stale;
  if (files->present) names.emplace_back(helper::kFileName);
  if (helper::is_helper_file_name(lowered(files->running))) {
    if (auto s = end(); !s) return s.error();
  }
  for (const auto& n : names) {
    if (auto d = delete_if_present(n); !d) return d.error();
  }
  return names;
}

Result<std::vector<std::uint8_t>, std::string> load_helper_file(const std::string& explicit_path) {
  std::vector<std::string> candidates;
  if (!explicit_path.empty()) {
    candidates.push_back(explicit_path);
  } else {
#ifdef NXTLOOP_HELPER_RXE
    candidates.emplace_back(NXTLOOP_HELPER_RXE);
#endif
#ifdef NXTLOOP_HELPER_INSTALLED
    candidates.emplace_back(NXTLOOP_HELPER_INSTALLED);
#endif
  }
  if (candidates.empty()) {
    return std::string{"this nxtloop was built without the brick helper (nbc was not used): give --helper-file"};
  }
  std::string tried;
  for (const auto& path : candidates) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      tried += (tried.empty() ? "" : ", ") + path;
      continue;
    }
    std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    // Every NXT executable starts with its format's name (c_cmd.c cCmdReadFileHeader).
    static constexpr std::string_view kMagic = "MindstormsNXT";
    if (bytes.size() < kMagic.size() || !std::equal(kMagic.begin(), kMagic.end(), bytes.begin())) {
      return fmt::format("{} is not an NXT executable (.rxe): it does not start with \"MindstormsNXT\"", path);
    }
    return bytes;
  }
  return fmt::format("the brick helper file is not readable (tried {})", tried);
}

}  // namespace nxtloop::protocol
