// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloop adapters: the adapters the kernel lists and a classroom's robots on each; on this
// machine (no Bluetooth in the kernel) a clear error, and the configuration's count still.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "daemon/cli/adapters_command.hpp"

namespace nxtloop::daemon {
namespace {

class TwoAdapters final : public protocol::BluetoothSystem {
 public:
  int rfcomm_socket() override { return -1; }
  int bind(int, const std::string&) override { return -1; }
  Result<void> connect(const protocol::UniqueFd&, const std::string&, protocol::Milliseconds) override {
    return protocol::make_error(protocol::Errc::ConnectFailed);
  }
  Result<std::vector<protocol::BluetoothAdapter>> adapters() override {
    return std::vector<protocol::BluetoothAdapter>{{"hci0", "00:1A:7D:DA:71:01", true}, {"hci1", "00:1A:7D:DA:71:02", false}};
  }
};

struct Output {
  int status = -1;
  std::string out, err;
};

Output run(const AdaptersOptions& o, protocol::BluetoothSystem& system) {
  std::FILE* out = std::tmpfile();
  std::FILE* err = std::tmpfile();
  Output r;
  r.status = run_adapters(o, out, err, system);
  for (auto [f, s] : {std::pair{out, &r.out}, std::pair{err, &r.err}}) {
    std::rewind(f);
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s->append(buf, n);
    std::fclose(f);
  }
  return r;
}

std::string classroom() {
  const auto path = std::filesystem::temp_directory_path() / ("nxtloop-adapters-" + std::to_string(::getpid()) + ".toml");
  std::ofstream{path} << "[[robot]]\nname = \"a\"\nbrick = \"bt:00:16:53:00:00:01\"\n"
                      << "[[robot]]\nname = \"b\"\nbrick = \"bt:hci1/00:16:53:00:00:02\"\n"
                      << "[[robot]]\nname = \"c\"\nbrick = \"bt:00:16:53:00:00:03\"\nadapter = \"hci5\"\n"
                      << "[[robot]]\nname = \"d\"\nbrick = \"usb\"\n";
  return path.string();
}

TEST(Adapters, ListsEachAdapterWithTheRobotsOnIt) {
  TwoAdapters bt;
  AdaptersOptions o;
  o.config = classroom();
  const auto r = run(o, bt);
  std::filesystem::remove(o.config);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out,
            "hci0    00:1A:7D:DA:71:01  up    1 of 7 robots: a\n"
            "hci1    00:1A:7D:DA:71:02  down  1 of 7 robots: b\n"
            "hci5                not on this machine  1 of 7 robots: c\n");
}

TEST(Adapters, WithoutBluetoothAClearErrorAndTheConfigurationsCount) {
  AdaptersOptions o;
  o.config = classroom();
  const auto r = run(o, protocol::kernel_bluetooth());
  std::filesystem::remove(o.config);
  if (r.status == 0) GTEST_SKIP() << "this machine has Bluetooth";
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("nxtloop adapters: Bluetooth is not available on this machine"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("hci0                (not checked)  1 of 7 robots: a"), std::string::npos) << r.out;
}

TEST(Adapters, ABadConfigurationIsExitTwo) {
  TwoAdapters bt;
  AdaptersOptions o;
  o.config = "/no/such/classroom.toml";
  EXPECT_EQ(run(o, bt).status, 2);
}

}  // namespace
}  // namespace nxtloop::daemon
