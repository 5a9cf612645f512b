// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/status.hpp"

#include <array>

namespace nxtloop::protocol {
namespace {

struct StatusInfo {
  Status status;
  std::string_view name;
  std::string_view message;
};

constexpr std::array kStatuses{
    StatusInfo{Status::Success, "SUCCESS", "success: the brick carried out the command"},
    StatusInfo{Status::PendingCommunication, "PENDING_COMMUNICATION",
               "I2C transaction still in progress: poll again in a few milliseconds"},
    StatusInfo{Status::MailboxEmpty, "MAILBOX_EMPTY",
               "mailbox empty: the program on the brick has not written a message yet"},
    // ERR_RC_FAILED (c_cmd.iom): defined, but no code in the LEGO firmware sends it.
    StatusInfo{Status::RequestFailed, "REQUEST_FAILED",
               "request failed: LEGO firmware never sends this status, so the peer runs "
               "other firmware; a missing program or sound file is DATA_OUT_OF_RANGE (0xC0)"},
    StatusInfo{Status::UnknownOpcode, "UNKNOWN_OPCODE",
               "unknown opcode: the firmware does not implement this command; check the "
               "firmware version"},
    StatusInfo{Status::InsanePacket, "INSANE_PACKET",
               "insane packet: the telegram was malformed; check the link framing"},
    // ERR_RC_ILLEGAL_VAL, from cCmdHandleRemoteCommands (c_cmd.c): a bad port in any
    // direct command, STARTPROGRAM and PLAYSOUNDFILE when the file is not found, and
    // MESSAGEWRITE when the size is 0 or over 59 or the last byte is not NUL.
    StatusInfo{Status::DataOutOfRange, "DATA_OUT_OF_RANGE",
               "data out of range: a field is outside what the brick accepts (a bad port), "
               "the program or sound file does not exist on the brick, or a message is not "
               "NUL-terminated or is over 59 bytes"},
    StatusInfo{Status::BusError, "COMMUNICATION_BUS_ERROR",
               "communication bus error: the I2C sensor did not answer; check the cable and "
               "that the sensor is on the configured port"},
    StatusInfo{Status::BufferFull, "COMMUNICATION_BUFFER_FULL",
               "communication buffer full: the brick is still busy; send commands more slowly"},
    // Direct commands answer a bad port with ERR_RC_ILLEGAL_VAL (0xC0), never with this.
    StatusInfo{Status::InvalidChannel, "INVALID_CHANNEL",
               "invalid channel: a port number out of range (inputs 0-3, outputs 0-2); LEGO "
               "firmware answers a direct command's bad port with DATA_OUT_OF_RANGE (0xC0), "
               "not this"},
    StatusInfo{Status::ChannelNotConfigured, "CHANNEL_NOT_CONFIGURED",
               "channel not configured or busy: set the port to LOWSPEED_9V first, or wait "
               "for the previous I2C transaction to finish"},
    StatusInfo{Status::NoActiveProgram, "NO_ACTIVE_PROGRAM",
               "no active program: start a program on the brick first"},
    StatusInfo{Status::IllegalSize, "ILLEGAL_SIZE",
               "illegal size: an I2C transfer is at most 16 bytes each way"},
    // cCmdMessageWrite and cCmdMessageRead (c_cmd.c): queue 20 or more.
    StatusInfo{Status::IllegalMailbox, "ILLEGAL_MAILBOX",
               "illegal mailbox: mailboxes are numbered 0-19"},
    StatusInfo{Status::InvalidField, "INVALID_FIELD",
               "invalid field: the brick cannot address this field of the structure"},
    StatusInfo{Status::BadInputOutput, "BAD_INPUT_OUTPUT",
               "bad input or output: the port is not set up for this operation"},
    StatusInfo{Status::OutOfMemory, "OUT_OF_MEMORY",
               "out of memory on the brick: stop the running program or free flash"},
    StatusInfo{Status::NoMoreHandles, "NO_MORE_HANDLES",
               "no more handles: the brick has every file handle open; close files first"},
    StatusInfo{Status::NoSpace, "NO_SPACE",
               "no space: the brick's flash is full; delete files from the brick"},
    StatusInfo{Status::NoMoreFiles, "NO_MORE_FILES",
               "no more files: the brick holds as many files as it can; delete some"},
    StatusInfo{Status::EndOfFileExpected, "END_OF_FILE_EXPECTED",
               "end of file expected: more bytes were written than the file was opened for"},
    StatusInfo{Status::EndOfFile, "END_OF_FILE", "end of file: nothing more to read"},
    StatusInfo{Status::NotLinearFile, "NOT_A_LINEAR_FILE", "not a linear file"},
    StatusInfo{Status::FileNotFound, "FILE_NOT_FOUND", "file not found on the brick"},
    StatusInfo{Status::HandleAlreadyClosed, "HANDLE_ALREADY_CLOSED",
               "handle already closed"},
    StatusInfo{Status::NoLinearSpace, "NO_LINEAR_SPACE",
               "no linear space: the flash has no contiguous room; delete files (the brick then "
               "defragments)"},
    StatusInfo{Status::UndefinedError, "UNDEFINED_ERROR", "undefined loader error"},
    StatusInfo{Status::FileIsBusy, "FILE_IS_BUSY",
               "file is busy: it is open, or it is the running program"},
    StatusInfo{Status::NoWriteBuffers, "NO_WRITE_BUFFERS", "no write buffers free on the brick"},
    StatusInfo{Status::AppendNotPossible, "APPEND_NOT_POSSIBLE", "append not possible"},
    StatusInfo{Status::FileIsFull, "FILE_IS_FULL",
               "file is full: the write goes past the size the file was opened with"},
    StatusInfo{Status::FileExists, "FILE_EXISTS",
               "file exists: delete it before writing it again"},
    StatusInfo{Status::ModuleNotFound, "MODULE_NOT_FOUND",
               "module not found: the firmware has no module with this id (READ IO MAP)"},
    StatusInfo{Status::OutOfBoundary, "OUT_OF_BOUNDARY",
               "out of boundary: the offset and count reach past the module's IO map (READ IO MAP)"},
    StatusInfo{Status::IllegalFileName, "ILLEGAL_FILE_NAME",
               "illegal file name: names are 1-15 characters, a dot and an extension of up to "
               "3 (19 in all)"},
    StatusInfo{Status::IllegalHandle, "ILLEGAL_HANDLE", "illegal handle: no open file has it"},
    StatusInfo{Status::BadArguments, "BAD_ARGUMENTS",
               "bad arguments: the brick rejected the command's fields"},
};

const StatusInfo* find(Status status) noexcept {
  for (const auto& info : kStatuses) {
    if (info.status == status) return &info;
  }
  return nullptr;
}

}  // namespace

bool is_known_status(std::uint8_t byte) noexcept {
  return find(Status{byte}) != nullptr && !is_loader_status(byte);
}

std::string_view status_name(Status status) noexcept {
  const auto* info = find(status);
  return info ? info->name : std::string_view{"UNKNOWN"};
}

std::string_view status_message(Status status) noexcept {
  const auto* info = find(status);
  return info ? info->message
              : std::string_view{
                    "unknown status: no NXT firmware sends this byte; the reply "
                    "is corrupt or the peer is not an NXT"};
}

}  // namespace nxtloop::protocol
