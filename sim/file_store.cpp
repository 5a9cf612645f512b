// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/file_store.hpp"

#include <algorithm>
#include <cctype>

namespace nxtloop::sim {

using protocol::Status;

namespace {

char lower(char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

bool iequal(std::string_view a, std::string_view b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) { return lower(x) == lower(y); });
}

}  // namespace

bool name_matches(std::string_view pattern, std::string_view file) noexcept {
  const auto split = [](std::string_view s) {
    const auto dot = s.rfind('.');
    return dot == std::string_view::npos ? std::pair{s, std::string_view{}}
                                         : std::pair{s.substr(0, dot), s.substr(dot + 1)};
  };
  const auto [pn, pe] = split(pattern);
  const auto [fn, fe] = split(file);
  return (pn == "*" || iequal(pn, fn)) && (pe == "*" || iequal(pe, fe));
}

bool linear_file_name(std::string_view name) noexcept {
  // cCommCheckSysFileType: the upper-cased name contains ".RXE", ".SYS" or ".RTM".
  std::string up;
  up.reserve(name.size());
  for (char c : name) up.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  return up.find(".RXE") != std::string::npos || up.find(".SYS") != std::string::npos ||
         up.find(".RTM") != std::string::npos;
}

std::uint32_t FileStore::sectors_for(std::uint32_t size) noexcept {
  // dLoaderCreateFileHeader: the body, the fixed header and a 2-byte sector-table entry for
  // every sector after the first, recounted once if the table itself adds a sector.
  std::uint64_t bytes = std::uint64_t{size} + kHeaderFixedSize;
  std::uint64_t n = (bytes - 1) >> 8;
  bytes += n << 1;
  const std::uint64_t more = ((bytes - 1) >> 8) - n;
  if (more != 0) bytes += more << 1;
  return static_cast<std::uint32_t>(((bytes - 1) >> 8) + 1);
}

std::uint32_t FileStore::space_in(std::uint32_t sectors) noexcept {
  // dLoaderCalcFreeFileSpace: the sectors' bytes less the header a file filling them needs.
  if (sectors == 0) return 0;
  const std::uint32_t space = sectors * kSectorSize;
  std::uint32_t table = sectors - 1;
  if ((((table << 1) + kHeaderFixedSize) & (kSectorSize - 1)) < 4 && table > 0) --table;
  std::uint32_t header = kHeaderFixedSize + (table << 1);
  if (header & 3) header += 4 - (header & 3);
  return space > header ? space - header : 0;
}

FileStore::FileStore(std::uint32_t capacity_bytes) : capacity_sectors_(capacity_bytes / kSectorSize) {
  refresh_reported();
}

std::uint32_t FileStore::used_sectors() const noexcept {
  std::uint32_t used = 0;
  for (const auto& f : files_) used += sectors_for(static_cast<std::uint32_t>(f.bytes.size()));
  for (const auto& h : handles_) {
    if (h.state == State::Downloading) used += h.sectors;
  }
  return used;
}

std::uint32_t FileStore::free_bytes() const noexcept {
  const std::uint32_t used = used_sectors();
  return used >= capacity_sectors_ ? 0 : space_in(capacity_sectors_ - used);
}

std::size_t FileStore::open_handles() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(handles_.begin(), handles_.end(), [](const Handle& h) { return h.state != State::Free; }));
}

int FileStore::free_handle() {
  // dLoaderGetFreeHandle: the lowest free one, marked BUSY.
  for (std::size_t i = 0; i < handles_.size(); ++i) {
    if (handles_[i].state == State::Free) {
      handles_[i].state = State::Busy;
      return static_cast<int>(i);
    }
  }
  return -1;
}

int FileStore::find_from(std::string_view pattern, int after) const {
  for (int i = after + 1; i < static_cast<int>(files_.size()); ++i) {
    if (name_matches(pattern, files_[static_cast<std::size_t>(i)].name)) return i;
  }
  return -1;
}

FileStore::Outcome FileStore::find(std::string_view pattern) {
  // dLoaderFind: a free handle (dLoaderGetFreeHandle), the name's length (FILENAME_LENGTH),
  // the pattern kept on the handle (dLoaderInsertSearchStr), the first match
  // (dLoaderFindNext). The handle stays taken (BUSY) on every outcome but the first: the
  // caller frees it when it fails.
  const int h = free_handle();
  if (h < 0) return {Status::NoMoreHandles, 0};
  Handle& handle = handles_[static_cast<std::size_t>(h)];
  const Outcome found{Status::Success, static_cast<std::uint8_t>(h)};
  if (pattern.size() > kMaxNameLength) return {Status::IllegalFileName, found.handle};
  handle.pattern = std::string{pattern};
  handle.position = find_from(pattern, -1);
  return handle.position < 0 ? Outcome{Status::FileNotFound, found.handle} : found;
}

FileStore::Outcome FileStore::release(Outcome o) {
  handles_[o.handle].state = State::Free;
  return o;
}

void FileStore::insert_front(File f) {
  // dLoaderInsertPtrTable: the new file is entry 0; every open handle's FileIndex moves up.
  files_.insert(files_.begin(), std::move(f));
  for (auto& h : handles_) {
    if (h.state != State::Free && h.position >= 0) ++h.position;
  }
}

void FileStore::erase_at(int position) {
  // dLoaderDeleteFilePtr: the entries above move down, and so do the handles on them.
  files_.erase(files_.begin() + position);
  for (auto& h : handles_) {
    if (h.state != State::Free && h.position > position) --h.position;
  }
}

FileStore::Outcome FileStore::open_write(std::string_view name, std::uint32_t size) {
  const Outcome found = find(name);
  if (found.status == Status::NoMoreHandles) return found;
  const auto handle_byte = found.handle;
  Handle& handle = handles_[handle_byte];
  // Every failure closes the handle again (cLoaderFileRq OPENWRITE).
  const auto fail = [&](Status s) { return release({s, handle_byte}); };
  if (found.status == Status::IllegalFileName) return fail(Status::IllegalFileName);
  if (found.status == Status::Success) return fail(Status::FileExists);
  std::size_t downloads = 0;
  for (const auto& other : handles_) {
    if (other.state != State::Downloading) continue;
    ++downloads;
    if (iequal(other.file.name, name)) return fail(Status::FileExists);  // dLoaderCheckDownload
  }
  if (files_.size() + downloads >= kMaxFiles) return fail(Status::NoMoreFiles);
  if (downloads >= kMaxWriteBuffers) return fail(Status::NoWriteBuffers);
  const std::uint32_t used = used_sectors();
  const std::uint32_t free_sectors = used >= capacity_sectors_ ? 0 : capacity_sectors_ - used;
  if (size > space_in(free_sectors) || sectors_for(size) > free_sectors) return fail(Status::NoSpace);
  handle.state = State::Downloading;
  handle.position = -1;
  handle.file = File{std::string{name}, {}, linear_file_name(name)};
  handle.file.bytes.reserve(size);
  handle.remaining = size;
  handle.sectors = sectors_for(size);
  handle.overflow = false;
  refresh_reported();
  return {Status::Success, handle_byte};
}

FileStore::Outcome FileStore::write(std::uint8_t h, std::span<const std::uint8_t> data, std::uint16_t& written) {
  written = 0;
  // A handle not open for writing: d_loader.c dLoaderWriteData -> dLoaderCheckHandle(Handle, DOWNLOADING).
  if (h >= kMaxHandles || handles_[h].state != State::Downloading) return {Status::IllegalHandle, h};
  Handle& handle = handles_[h];
  std::size_t n = data.size();
  if (n > handle.remaining) {
    // Only up to the declared size; the error stays until the handle is closed.
    n = handle.remaining;
    handle.overflow = true;
  }
  handle.file.bytes.insert(handle.file.bytes.end(), data.begin(), data.begin() + static_cast<std::ptrdiff_t>(n));
  handle.remaining -= static_cast<std::uint32_t>(n);
  written = static_cast<std::uint16_t>(n);
  return {handle.overflow ? Status::EndOfFileExpected : Status::Success, h};
}

FileStore::Outcome FileStore::close(std::uint8_t h) {
  if (h >= kMaxHandles) return {Status::Success, h};  // out of the table: nothing, and SUCCESS
  Handle& handle = handles_[h];
  if (handle.state == State::Free) return {Status::HandleAlreadyClosed, h};
  if (handle.state == State::Downloading) {
    const bool complete = !handle.overflow && handle.remaining == 0;
    handle.sectors = 0;
    handle.state = State::Busy;  // still open while the table changes, as in the firmware
    if (complete) {
      insert_front(std::move(handle.file));
      handle.position = 0;
    }
    handle.file = {};
  }
  handle.state = State::Free;
  return {Status::Success, h};
}

Status FileStore::remove(std::string_view name) {
  const Outcome found = find(name);
  if (found.status == Status::NoMoreHandles) return found.status;
  const Handle& handle = handles_[found.handle];
  const auto done = [&](Status s) {
    release({s, found.handle});
    refresh_reported();  // cLoaderFileRq DELETE refreshes FreeUserFlash whatever happened
    return s;
  };
  if (found.status != Status::Success) return done(found.status);
  for (std::size_t i = 0; i < handles_.size(); ++i) {
    const auto& other = handles_[i];
    if (i != found.handle && (other.state == State::Busy || other.state == State::Downloading) &&
        other.position == handle.position) {
      return done(Status::FileIsBusy);  // dLoaderCheckFiles
    }
  }
  erase_at(handle.position);
  return done(Status::Success);
}

FileStore::Found FileStore::find_first(std::string_view pattern) {
  Found f;
  f.outcome = find(pattern);
  if (f.outcome.status == Status::NoMoreHandles) return f;
  if (f.outcome.status != Status::Success) {
    release(f.outcome);  // cLoaderFileRq FINDFIRST closes the handle on an error
    return f;
  }
  Handle& handle = handles_[f.outcome.handle];
  handle.state = State::Searching;
  const auto& file = files_[static_cast<std::size_t>(handle.position)];
  f.name = file.name;
  f.size = static_cast<std::uint32_t>(file.bytes.size());
  return f;
}

FileStore::Found FileStore::find_next(std::uint8_t h) {
  Found f;
  f.outcome.handle = h;
  if (h >= kMaxHandles) {
    // The loader indexes its table with it unchecked; here it is an illegal handle.
    f.outcome.status = Status::IllegalHandle;
    return f;
  }
  Handle& handle = handles_[h];
  const int pos = find_from(handle.pattern, handle.position);
  if (pos < 0) {
    f.outcome.status = Status::FileNotFound;  // the handle stays as it is: the host closes it
    return f;
  }
  handle.position = pos;
  const auto& file = files_[static_cast<std::size_t>(pos)];
  f.name = file.name;
  f.size = static_cast<std::uint32_t>(file.bytes.size());
  return f;
}

const FileStore::File* FileStore::lookup(std::string_view pattern) const {
  const bool handle_free =
      std::any_of(handles_.begin(), handles_.end(), [](const Handle& h) { return h.state == State::Free; });
  if (!handle_free || pattern.size() > kMaxNameLength) return nullptr;
  const int pos = find_from(pattern, -1);
  return pos < 0 ? nullptr : &files_[static_cast<std::size_t>(pos)];
}

FileStore::Outcome FileStore::open_program(std::string_view pattern) {
  const Outcome found = find(pattern);
  if (found.status == Status::NoMoreHandles) return found;
  const auto handle_byte = found.handle;
  const Handle& handle = handles_[handle_byte];
  const auto fail = [&](Status s) { return release({s, handle_byte}); };
  if (found.status != Status::Success) return fail(found.status);
  const auto& file = files_[static_cast<std::size_t>(handle.position)];
  if (!file.linear) return fail(Status::NotLinearFile);
  // cCmdActivateProgram bails out on an empty file (DataSize 0) too.
  if (file.bytes.empty()) return fail(Status::UndefinedError);
  return {Status::Success, handle_byte};  // BUSY, held
}

const FileStore::File* FileStore::held_file(std::uint8_t h) const {
  if (h >= kMaxHandles) return nullptr;
  const auto& handle = handles_[h];
  if (handle.state != State::Busy || handle.position < 0 ||
      handle.position >= static_cast<int>(files_.size())) {
    return nullptr;
  }
  return &files_[static_cast<std::size_t>(handle.position)];
}

void FileStore::release(std::uint8_t h) {
  if (h < kMaxHandles && handles_[h].state == State::Busy) handles_[h].state = State::Free;
}

Status FileStore::store(std::string_view name, std::vector<std::uint8_t> bytes) {
  if (name.empty() || name.size() > kMaxNameLength) return Status::IllegalFileName;
  for (std::size_t i = 0; i < files_.size(); ++i) {
    if (iequal(files_[i].name, name)) {
      erase_at(static_cast<int>(i));
      break;
    }
  }
  std::size_t downloads = 0;
  for (const auto& h : handles_) downloads += h.state == State::Downloading ? 1 : 0;
  if (files_.size() + downloads >= kMaxFiles) return Status::NoMoreFiles;
  if (bytes.size() > free_bytes()) return Status::NoSpace;
  insert_front(File{std::string{name}, std::move(bytes), linear_file_name(name)});
  refresh_reported();
  return Status::Success;
}

const FileStore::File* FileStore::file(std::string_view name) const {
  for (const auto& f : files_) {
    if (iequal(f.name, name)) return &f;
  }
  return nullptr;
}

}  // namespace nxtloop::sim
