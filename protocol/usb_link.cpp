// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/usb_link.hpp"

#include <libusb-1.0/libusb.h>

#include <cctype>

#include "protocol/opcode.hpp"

namespace nxtloop::protocol {

// ---- UsbLink ---------------------------------------------------------------------------

UsbLink::UsbLink(std::unique_ptr<UsbTransport> transport, std::string name)
    : transport_(std::move(transport)), name_(std::move(name)) {}

Result<void> UsbLink::send(std::span<const std::uint8_t> telegram, Milliseconds timeout) {
  if (telegram.empty() || telegram.size() > kMaxTelegramSize) {
    Error e = make_error(Errc::InvalidArgument, "a telegram is 1 to 64 bytes");
    e.actual = static_cast<std::int32_t>(telegram.size());
    return e;
  }
  auto sent = transport_->bulk_write(telegram, timeout);
  if (!sent) return sent.error();
  if (*sent != telegram.size()) {
    Error e = make_error(Errc::PartialTransfer, "the brick took only part of the telegram");
    e.expected = static_cast<std::int32_t>(telegram.size());
    e.actual = static_cast<std::int32_t>(*sent);
    return e;
  }
  return {};
}

Result<std::size_t> UsbLink::receive(std::span<std::uint8_t> out, Milliseconds timeout) {
  if (out.size() < kMaxTelegramSize) return make_error(Errc::BufferTooSmall);
  // A zero-length packet carries no telegram; anything else is one whole telegram, because
  // the NXT sends each reply as a single bulk transfer of at most one 64-byte packet.
  for (int zero_length_packets = 0; zero_length_packets < 4; ++zero_length_packets) {
    auto got = transport_->bulk_read(out.first(kMaxTelegramSize), timeout);
    if (!got) return got.error();
    if (*got > 0) return *got;
  }
  return make_error(Errc::PartialTransfer, "the brick sent only empty packets");
}

// ---- libusb ----------------------------------------------------------------------------

namespace {

Error usb_error(int code, const char* detail) {
  Errc errc = Errc::UsbError;
  switch (code) {
    case LIBUSB_ERROR_TIMEOUT: errc = Errc::Timeout; break;
    case LIBUSB_ERROR_NO_DEVICE: errc = Errc::Disconnected; detail = "the NXT was unplugged or switched off"; break;
    case LIBUSB_ERROR_ACCESS:
      errc = Errc::AccessDenied;
      detail = "no permission to use the NXT's USB device: install the udev rule "
               "(scripts/install-udev-rule), then replug the brick";
      break;
    case LIBUSB_ERROR_NOT_FOUND: errc = Errc::NoDevice; break;
    case LIBUSB_ERROR_BUSY:
      detail = "another program or driver holds the NXT's USB interface";
      break;
    default: break;
  }
  Error e = make_error(errc, detail);
  e.sys_code = code;
  return e;
}

class LibusbTransport final : public UsbTransport {
 public:
  LibusbTransport(libusb_context* ctx, libusb_device_handle* handle) : ctx_(ctx), handle_(handle) {}
  ~LibusbTransport() override {
    libusb_release_interface(handle_, kNxtInterface);
    libusb_close(handle_);
    libusb_exit(ctx_);
  }
  LibusbTransport(const LibusbTransport&) = delete;
  LibusbTransport& operator=(const LibusbTransport&) = delete;

  Result<std::size_t> bulk_write(std::span<const std::uint8_t> data, Milliseconds timeout) override {
    return transfer(kNxtBulkOut, const_cast<std::uint8_t*>(data.data()), data.size(), timeout);
  }
  Result<std::size_t> bulk_read(std::span<std::uint8_t> data, Milliseconds timeout) override {
    return transfer(kNxtBulkIn, data.data(), data.size(), timeout);
  }

 private:
  Result<std::size_t> transfer(std::uint8_t endpoint, std::uint8_t* data, std::size_t size,
                               Milliseconds timeout) {
    int transferred = 0;
    const int rc = libusb_bulk_transfer(handle_, endpoint, data, static_cast<int>(size),
                                        &transferred, static_cast<unsigned>(timeout.count()));
    if (rc == LIBUSB_ERROR_TIMEOUT && transferred > 0) {
      // A timeout can leave a transfer half done: say so rather than lose the count.
      Error e = make_error(Errc::PartialTransfer, "the transfer timed out part way");
      e.expected = static_cast<std::int32_t>(size);
      e.actual = transferred;
      return e;
    }
    if (rc != 0) {
      return usb_error(rc, endpoint == kNxtBulkOut ? "bulk write to the NXT failed"
                                                   : "bulk read from the NXT failed");
    }
    return static_cast<std::size_t>(transferred);
  }
  libusb_context* ctx_;
  libusb_device_handle* handle_;
};

std::string read_serial(libusb_device_handle* handle, const libusb_device_descriptor& desc) {
  unsigned char text[64] = {};
  if (desc.iSerialNumber == 0) return {};
  const int n = libusb_get_string_descriptor_ascii(handle, desc.iSerialNumber, text, sizeof text);
  if (n <= 0) return {};
  return normalize_usb_serial({reinterpret_cast<const char*>(text), static_cast<std::size_t>(n)});
}

}  // namespace

std::string normalize_usb_serial(std::string_view serial) {
  std::string out;
  for (char c : serial) {
    if (c == ':' || c == '\0' || std::isspace(static_cast<unsigned char>(c))) continue;
    out.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  }
  return out;
}

Result<std::unique_ptr<Link>> open_usb(std::string_view serial) {
  const std::string wanted = normalize_usb_serial(serial);
  libusb_context* ctx = nullptr;
  if (const int rc = libusb_init(&ctx); rc != 0) {
    return usb_error(rc, "libusb could not start: is /dev/bus/usb (or sysfs) available?");
  }
  libusb_device** devices = nullptr;
  const ssize_t count = libusb_get_device_list(ctx, &devices);
  if (count < 0) {
    libusb_exit(ctx);
    return usb_error(static_cast<int>(count), "cannot list USB devices");
  }
  libusb_device_handle* handle = nullptr;
  std::string serial_found;
  Error failure = make_error(
      Errc::NoDevice, wanted.empty()
                          ? "no NXT on USB: is it switched on and plugged in? is the udev rule "
                            "installed? (scripts/install-udev-rule)"
                          : "no NXT with that serial number on USB: the serial is the brick's "
                            "Bluetooth address in hex (nxtloop info --brick usb shows it)");
  for (ssize_t i = 0; i < count && handle == nullptr; ++i) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(devices[i], &desc) != 0) continue;
    if (desc.idVendor != kLegoVendorId || desc.idProduct != kNxtProductId) continue;
    libusb_device_handle* h = nullptr;
    if (const int rc = libusb_open(devices[i], &h); rc != 0) {
      failure = usb_error(rc, "cannot open the NXT's USB device");
      continue;
    }
    const std::string s = read_serial(h, desc);
    if (!wanted.empty() && s != wanted) {
      libusb_close(h);
      continue;
    }
    handle = h;
    serial_found = s;
  }
  libusb_free_device_list(devices, 1);
  if (handle == nullptr) {
    libusb_exit(ctx);
    return failure;
  }
  auto fail = [&](int rc, const char* what) -> Result<std::unique_ptr<Link>> {
    libusb_close(handle);
    libusb_exit(ctx);
    return usb_error(rc, what);
  };
  if (libusb_kernel_driver_active(handle, kNxtInterface) == 1) {
    if (const int rc = libusb_detach_kernel_driver(handle, kNxtInterface); rc != 0) {
      return fail(rc, "cannot detach the kernel driver bound to the NXT");
    }
  }
  int config = 0;
  if (libusb_get_configuration(handle, &config) == 0 && config != kNxtConfiguration) {
    if (const int rc = libusb_set_configuration(handle, kNxtConfiguration); rc != 0) {
      return fail(rc, "cannot select the NXT's USB configuration");
    }
  }
  if (const int rc = libusb_claim_interface(handle, kNxtInterface); rc != 0) {
    return fail(rc, "cannot claim the NXT's USB interface");
  }
  auto transport = std::make_unique<LibusbTransport>(ctx, handle);
  const std::string name = serial_found.empty() ? std::string{"usb"} : "usb:" + serial_found;
  return std::unique_ptr<Link>{std::make_unique<UsbLink>(std::move(transport), name)};
}

}  // namespace nxtloop::protocol
