// SPDX-License-Identifier: GPL-3.0-or-later
// The host's side of the brick helper (protocol/helper/CONTRACT.md): finds it on the brick,
// uploads it when it is missing, stale or foreign, starts it and waits until it really runs
// (the firmware starts programs asynchronously), shakes hands, then reads its frames and
// sends it commands. Set-up (install, start, handshake) may allocate and takes replies; the
// per-cycle calls (next_sample, poll_sample, drive) do not allocate, and over a stream
// next_sample and drive cost no reply at all.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "protocol/brick_client.hpp"
#include "protocol/clock.hpp"
#include "protocol/helper_contract.hpp"

namespace nxtloop::protocol {

// What the brick holds of the helper.
struct HelperFiles {
  bool present = false;           // helper::kFileName is on the brick
  std::uint32_t size = 0;         // its size
  std::vector<std::string> stale;  // other versions' files (nxtloop_h<N>.rxe)
  std::string running;            // the program running now, "" if none
  std::uint32_t free_flash = 0;
};

struct HelperInstall {
  bool uploaded = false;      // false: the file on the brick was already this one
  std::vector<std::string> deleted;  // stale or foreign files removed
  std::uint32_t bytes = 0;
  int telegrams = 0;          // WRITE telegrams sent
};

class HelperClient {
 public:
  // Progress of an upload: bytes written so far, of total.
  using Progress = std::function<void(std::uint32_t done, std::uint32_t total)>;

  HelperClient(BrickClient& client, Clock& clock);

  // Every .rxe on the brick (FIND FIRST/NEXT), the running program, the free flash.
  Result<HelperFiles> inspect();
  // Puts `rxe` on the brick as helper::kFileName unless a file of that size is there:
  // deletes stale versions and a foreign file of the same name (stopping it first if it
  // runs), then OPEN WRITE, WRITEs of 61 bytes, CLOSE. NoSpace and the loader's other
  // statuses come back as BrickStatus errors; a half-written file is deleted.
  Result<HelperInstall> install(std::span<const std::uint8_t> rxe, const Progress& progress = {},
                                bool force = false);
  // Starts the helper unless it runs already (then `*reused` is set) and waits until the
  // firmware runs it: GETCURRENTPROGRAMNAME names it, within `wait`. Another program running
  // is stopped first; a start the firmware lost (during an end screen) is sent again.
  Result<void> start(Milliseconds wait = Milliseconds{4000}, bool* reused = nullptr);
  // Sends a hello and waits for its answer: over a stream the hello frame, over the
  // mailbox transport by polling outbox 11.
  Result<helper::Hello> handshake(const helper::HelloCommand& hello, Milliseconds wait = Milliseconds{1000});
  // The next sample frame on a stream (hello frames are skipped, a corrupt frame is a
  // BadField error), or Timeout.
  Result<helper::Sample> next_sample(Milliseconds timeout);
  // The newest sample over the mailbox transport (one MESSAGEREAD); nullopt: none since the
  // last read.
  Result<std::optional<helper::Sample>> poll_sample();
  // Motor powers, without reply; seq grows by one a command.
  Result<void> drive(int left, int right);
  // Stop command (power 0, brake, then coast); waits up to `wait` for a frame that acks it
  // (a stream only). The helper keeps running.
  Result<void> stop(helper::Transport transport, Milliseconds wait = Milliseconds{500});
  // STOPPROGRAM. When the helper wrote to a Bluetooth stream, the firmware closes that
  // stream as the program ends (c_cmd.c cCmdCtrl, VM_RESET2: SETCMDMODE): nothing sent
  // after this gets through on such a link, so it comes last.
  Result<void> end();
  // Stops the helper if it runs and deletes every helper file. Answers the files deleted.
  Result<std::vector<std::string>> remove();

  std::uint16_t last_seq() const noexcept { return seq_; }
  // Frames skipped because they were corrupt.
  std::uint64_t corrupt_frames() const noexcept { return corrupt_frames_; }

 private:
  std::uint16_t next_seq() noexcept;                      // the next command's sequence number
  Result<void> delete_if_present(const std::string& name);  // DELETE; FILE_NOT_FOUND is no failure
  Result<void> send_text(const helper::Command& command);
  BrickClient& client_;
  Clock& clock_;
  std::uint16_t seq_ = 0;
  std::uint64_t corrupt_frames_ = 0;
};

// The helper's .rxe as built with this program: `explicit_path` if given, else the build
// tree's (NXTLOOP_HELPER_RXE) or the installed copy. Empty with a reason when none is
// readable.
Result<std::vector<std::uint8_t>, std::string> load_helper_file(const std::string& explicit_path = {});

}  // namespace nxtloop::protocol
