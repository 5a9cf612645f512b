// SPDX-License-Identifier: GPL-3.0-or-later
// The brick's user flash as the loader keeps it (LEGO firmware v1.29, d_loader.c and
// c_loader.c cLoaderFileRq; the direct-command side is c_comm.c cCommInterpreteCmd): a
// table of files, newest first; sixteen handles; four write buffers; the flash counted in
// 256-byte sectors with each file's header. This is not the hot path: files are vectors.
//
// What it follows, function by function:
//   open_write   dLoaderCreateFileHeader: a handle (NOMOREHANDLES), the name (ILLEGALFILENAME
//                over 19 characters), a file of that name (FILEEXISTS), one being written
//                (dLoaderCheckDownload: FILEEXISTS), the table (dLoaderAvailFileNo:
//                NOMOREFILES), a write buffer (NOWRITEBUFFERS), the room (NOSPACE when the
//                size is over the free flash); the whole size is reserved at once. A file
//                named .rxe, .sys or .rtm is written linear (cCommCheckSysFileType): only
//                such a file can run (dLoaderGetFilePtr NOTLINEARFILE)
//   write        dLoaderWriteData: only up to the declared size; past it the count is what
//                fitted and the status EOFEXSPECTED (0x84), also for every later write
//   close        dLoaderCloseHandle: a complete file without overflow enters the table
//                (dLoaderInsertPtrTable, at the front); an incomplete or overflowed one is
//                dropped and its room freed; either way the status is SUCCESS. A handle of
//                16 or more answers SUCCESS too; a free one HANDLEALREADYCLOSED
//   remove       dLoaderDelete: the first match (FILENOTFOUND), not open elsewhere
//                (dLoaderCheckFiles: FILEISBUSY, e.g. the running program's file)
//   find_first   dLoaderFind with SEARCHING: the handle stays open on success, is closed on
//                FILENOTFOUND
//   find_next    dLoaderFindNext on the handle as it is (the loader does not check it: a
//                closed search's handle goes on from its stale state); FILENOTFOUND leaves
//                the handle open
// The free flash (dLoaderCalcFreeFileSpace of the free sectors) is what a new file may
// take; GET DEVICE INFO reports the loader IO map's copy (IOMapLoader.FreeUserFlash), which
// cLoaderFileRq refreshes after OPEN WRITE and DELETE but not after CLOSE.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "protocol/status.hpp"

namespace nxtloop::sim {

// The loader's FINDFIRST match (d_loader.c dLoaderCheckName): case-insensitive, and "*"
// for a whole name or a whole extension ("*.rxe", "demo.*", "*.*").
bool name_matches(std::string_view pattern, std::string_view file) noexcept;
// A file the loader writes linear (c_comm.c cCommCheckSysFileType): .rxe, .sys, .rtm.
bool linear_file_name(std::string_view name) noexcept;

class FileStore {
 public:
  static constexpr std::size_t kMaxHandles = 16;       // m_sched.h MAX_HANDLES
  static constexpr std::size_t kMaxWriteBuffers = 4;   // d_loader.c MAX_WRITE_BUFFERS
  static constexpr std::size_t kMaxFiles = 127;        // d_loader.c MAX_FILES (FILETABLE_SIZE - 1)
  static constexpr std::size_t kMaxNameLength = 19;    // modules.h FILENAME_LENGTH
  static constexpr std::uint32_t kSectorSize = 256;    // d_loader.h SECTORSIZE
  static constexpr std::uint32_t kHeaderFixedSize = 36;  // d_loader.h HEADERFIXEDSIZE

  struct File {
    std::string name;
    std::vector<std::uint8_t> bytes;
    bool linear = false;
  };
  // A loader status and the handle byte the reply carries (LOADER_ERR_BYTE, LOADER_HANDLE).
  struct Outcome {
    protocol::Status status = protocol::Status::Success;
    std::uint8_t handle = 0;
    bool ok() const noexcept { return status == protocol::Status::Success; }
  };
  struct Found {
    Outcome outcome;
    std::string name;
    std::uint32_t size = 0;
  };

  // capacity_bytes: the user flash, counted in whole sectors.
  explicit FileStore(std::uint32_t capacity_bytes);

  // ---- the loader's commands ----
  Outcome open_write(std::string_view name, std::uint32_t size);
  Outcome write(std::uint8_t handle, std::span<const std::uint8_t> data, std::uint16_t& written);
  Outcome close(std::uint8_t handle);
  protocol::Status remove(std::string_view name);
  Found find_first(std::string_view pattern);
  Found find_next(std::uint8_t handle);

  // ---- the VM's side ----
  // FINDFIRST and CLOSE at once, as RC_START_PROGRAM and RC_PLAY_SOUND_FILE do: whether a
  // file matches (and a handle was free to look).
  const File* lookup(std::string_view pattern) const;
  // OPENREADLINEAR (dLoaderGetFilePtr): a BUSY handle on the first match, which must be
  // linear and not empty; the VM holds it while the program runs (c_cmd.c
  // cCmdActivateProgram, ActiveProgHandle). Outcome not ok: the program cannot load.
  Outcome open_program(std::string_view pattern);
  // The file a BUSY handle holds (nullptr if the handle holds none).
  const File* held_file(std::uint8_t handle) const;
  void release(std::uint8_t handle);  // the VM closing its handle

  // ---- for tests and nxtemu ----
  // Stores a whole file as an upload would, replacing one of the same name. IllegalFileName,
  // NoMoreFiles or NoSpace when it cannot.
  protocol::Status store(std::string_view name, std::vector<std::uint8_t> bytes);
  const File* file(std::string_view name) const;  // by exact name, case-insensitively
  const std::vector<File>& files() const noexcept { return files_; }  // newest first
  // What a new file may take now (dLoaderReturnFreeUserFlash).
  std::uint32_t free_bytes() const noexcept;
  // What GET DEVICE INFO reports (IOMapLoader.FreeUserFlash).
  std::uint32_t reported_free_bytes() const noexcept { return reported_free_; }
  std::size_t open_handles() const noexcept;

  // The sectors a file of `size` bytes takes with its header and sector table
  // (dLoaderCreateFileHeader), and the largest file `sectors` free sectors hold
  // (dLoaderCalcFreeFileSpace).
  static std::uint32_t sectors_for(std::uint32_t size) noexcept;
  static std::uint32_t space_in(std::uint32_t sectors) noexcept;

 private:
  enum class State : std::uint8_t { Free, Busy, Downloading, Searching };
  struct Handle {
    State state = State::Free;
    int position = -1;        // FileIndex: the file's place in the table (-1: none)
    std::string pattern;      // SearchStr
    // Downloading:
    File file;
    std::uint32_t remaining = 0;
    std::uint32_t sectors = 0;
    bool overflow = false;    // the write buffer's DLERROR
  };

  int free_handle();
  // dLoaderFind's steps on a free handle, which stays BUSY (release frees it).
  Outcome find(std::string_view pattern);
  Outcome release(Outcome o);
  int find_from(std::string_view pattern, int after) const;
  std::uint32_t used_sectors() const noexcept;
  void insert_front(File f);
  void erase_at(int position);
  void refresh_reported() noexcept { reported_free_ = free_bytes(); }

  std::uint32_t capacity_sectors_;
  std::vector<File> files_;  // FILEPTRTABLE order: newest first
  std::array<Handle, kMaxHandles> handles_{};
  std::uint32_t reported_free_ = 0;
};

}  // namespace nxtloop::sim
