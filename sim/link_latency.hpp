// SPDX-License-Identifier: GPL-3.0-or-later
// How long the emulated brick takes to answer (protocol/README.md section 6).
//   none   answers at once
//   usb    1 to 2 ms a reply (the default: clients that poll see realistic timing)
//   bt     12 to 18 ms a reply, and 30 ms between a reply and the next command
//   R[:G]  R ms a reply and G ms between a reply and the next command
// A running program's own telegrams (the helper's frames, BluetoothWrite) travel as a reply
// does: each arrives reply_min_ms..reply_max_ms after the program wrote it, in order, and
// sets no turnaround (that is the request/response gap). While one is being sent
// (push_busy_ms after it was written) the stream is busy: BluetoothStatus answers 0x20, and
// a telegram written then is not sent. For "bt" that is 4 ms: c_comm.c cCommReq(SENDDATA)
// hands the bytes to the UPD_SENDDATA state machine of cCommUpdateBt, which takes about three
// 1-ms cCommCtrl ticks (open stream: dBtSendMsg, then dBtCheckForTxBuf) before CommStat is
// SUCCESS, plus the UART time of a 26-byte frame at 460.8 kbaud (d_bt.r), about 0.6 ms
// (sim/README.md, "The helper model").
#pragma once

#include <string>
#include <string_view>

#include "protocol/result.hpp"

namespace nxtloop::sim {

struct LinkLatency {
  std::string name = "usb";
  double reply_min_ms = 1.0;
  double reply_max_ms = 2.0;
  double gap_after_reply_ms = 0.0;
  double push_busy_ms = 0.0;
  // A byte stream (Bluetooth, or any model but usb) carries a program's telegrams to the
  // host unasked; USB does not (the brick cannot push over USB: the host reads a mailbox).
  bool stream = false;

  static LinkLatency none() { return {"none", 0, 0, 0, 0, true}; }
  static LinkLatency usb() { return {"usb", 1, 2, 0, 0, false}; }
  static LinkLatency bluetooth() { return {"bt", 12, 18, 30, 4, true}; }
};

Result<LinkLatency, std::string> parse_link_latency(std::string_view text);

}  // namespace nxtloop::sim
