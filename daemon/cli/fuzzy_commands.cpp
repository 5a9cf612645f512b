// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/fuzzy_commands.hpp"

#include <fmt/format.h>

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <memory>
#include <vector>

#include "control/fuzzy_pd_export.hpp"
#include "daemon/cli/helper_scripts.hpp"

namespace nxtloop::daemon {
namespace {

bool parse_number(std::string_view& s, double& out) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  if (ec != std::errc{}) return false;
  s.remove_prefix(static_cast<std::size_t>(end - s.data()));
  return s.empty() || std::isspace(static_cast<unsigned char>(s.front()));
}

// The grid's CSV (e, r, E, R, u; point(i, j) gives a row's five values), then its plot by
// plot_surface.py with `plot_args` after the two file names.
template <class Point>
int write_surface(const SurfaceOptions& o, const std::string& what, Point point, std::vector<std::string> plot_args,
                  std::FILE* out, std::FILE* err) {
  std::ofstream csv{o.csv};
  if (!csv) {
    fmt::print(err, "nxtloop surface: cannot write {}\n", o.csv);
    return 1;
  }
  csv << "e,r,E,R,u\n";
  for (int i = 0; i < o.points; ++i) {
    for (int j = 0; j < o.points; ++j) {
      const auto [e, r, E, R, u] = point(i, j);
      csv << fmt::format("{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", e, r, E, R, u);
    }
  }
  csv.close();
  if (!csv) {
    fmt::print(err, "nxtloop surface: writing {} failed\n", o.csv);
    return 1;
  }
  fmt::print(out, "wrote {} ({} x {} points{})\n", o.csv, o.points, o.points, what);
  if (!o.plot.empty()) {
    plot_args.insert(plot_args.begin(), {o.csv, o.plot});
    const int status = run_script("plot_surface.py", plot_args);
    if (status != 0) {
      fmt::print(err, "nxtloop surface: plotting failed ({}); is python3-matplotlib installed? (scripts/setup)\n",
                 status);
      return 1;
    }
    fmt::print(out, "wrote {}\n", o.plot);
  }
  return 0;
}

// 2 with its line when the grid's size is out of range, else 0.
int bad_grid(const SurfaceOptions& o, std::FILE* err) {
  if (o.points >= 2 && o.points <= 2001) return 0;
  fmt::print(err, "nxtloop surface: --points must be 2 to 2001\n");
  return 2;
}

}  // namespace

int run_fuzzy(const control::FuzzyPdParams& params, control::FuzzyPdMethod method, std::istream& in,
              std::FILE* out, std::FILE* err) {
  if (const char* why = params.invalid()) {
    fmt::print(err, "nxtloop fuzzy: {}\n", why);
    return 2;
  }
  const control::FuzzyPd fpd{params, method};
  std::string line;
  for (long number = 1; std::getline(in, line); ++number) {
    std::string_view rest{line};
    double e = 0, r = 0;
    bool ok = parse_number(rest, e) && parse_number(rest, r);
    while (ok && !rest.empty() && std::isspace(static_cast<unsigned char>(rest.front()))) rest.remove_prefix(1);
    if (!ok || !rest.empty()) {
      fmt::print(err, "nxtloop fuzzy: line {}: expected two numbers \"e r\", got \"{}\"\n", number, line);
      return 2;
    }
    fmt::print(out, "{:.17g}\n", fpd(e, r));
  }
  return 0;
}

int run_surface(const control::FuzzyPdParams& params, control::FuzzyPdMethod method, const SurfaceOptions& o,
                std::FILE* out, std::FILE* err) {
  if (const char* why = params.invalid()) {
    fmt::print(err, "nxtloop surface: {}\n", why);
    return 2;
  }
  if (const int bad = bad_grid(o, err)) return bad;
  if (params.Ge == 0 || params.Gr == 0) {
    fmt::print(err, "nxtloop surface: Ge and Gr must not be 0 (the grid is in raw e and r)\n");
    return 2;
  }
  const control::FuzzyPd fpd{params, method};
  const double e_max = o.span * params.L / std::abs(params.Ge), r_max = o.span * params.L / std::abs(params.Gr);
  return write_surface(
      o, "",
      [&](int i, int j) {
        const double e = -e_max + 2 * e_max * i / (o.points - 1), r = -r_max + 2 * r_max * j / (o.points - 1);
        return std::array<double, 5>{e, r, params.Ge * e, params.Gr * r, fpd(e, r)};
      },
      {"--L", fmt::format("{:.17g}", params.L)}, out, err);
}

int run_controller_surface(const ControllerChoice& c, const control::FuzzyPdParams& params,
                           control::FuzzyPdMethod method, const SurfaceOptions& o, std::FILE* out, std::FILE* err) {
  if (c.kind == ControllerKind::FuzzyPd) return run_surface(params, method, o, out, err);
  if (const char* why = params.invalid()) {
    fmt::print(err, "nxtloop surface: {}\n", why);
    return 2;
  }
  if (const int bad = bad_grid(o, err)) return bad;
  std::unique_ptr<control::Controller> ctl;
  double e_min = -180, e_max = 180, r_max = o.span * params.L / std::abs(params.Gr), r_min = -r_max;
  if (c.kind == ControllerKind::Pid) {
    auto pid = control::linear_equivalent(params, 1e9);
    if (c.pid) pid.kp = (*c.pid)[0], pid.ki = (*c.pid)[1], pid.kd = (*c.pid)[2];
    ctl = std::make_unique<control::PidController>(pid);
    if (!std::isfinite(r_max)) r_min = -1000, r_max = 1000;
  } else if (c.file) {
    ctl = c.file->clone();
    e_min = c.file->error_min(), e_max = c.file->error_max();
    r_min = c.file->rate_min(), r_max = c.file->rate_max();
  } else {
    fmt::print(err, "nxtloop surface: no controller loaded\n");
    return 2;
  }
  return write_surface(
      o, ", " + describe(c),
      [&](int i, int j) {
        const double e = e_min + (e_max - e_min) * i / (o.points - 1), r = r_min + (r_max - r_min) * j / (o.points - 1);
        ctl->reset();
        return std::array<double, 5>{e, r, e, r, (*ctl)(e, r)};
      },
      {"--raw", "--title", c.name() + " control surface"}, out, err);
}

int run_export(const control::FuzzyPdParams& params, const std::string& format, const std::string& out_path,
               std::FILE* out, std::FILE* err) {
  if (const char* why = control::unexportable(params)) {
    fmt::print(err, "nxtloop export: {}\n", why);
    return 2;
  }
  std::string text;
  if (format == "fll") {
    text = control::to_fll(params);
  } else if (format == "fis") {
    text = control::to_fis(params);
  } else {
    fmt::print(err, "nxtloop export: --format must be fll or fis\n");
    return 2;
  }
  if (out_path.empty()) {
    fmt::print(out, "{}", text);
    return 0;
  }
  std::ofstream f{out_path};
  f << text;
  f.close();
  if (!f) {
    fmt::print(err, "nxtloop export: cannot write {}\n", out_path);
    return 1;
  }
  return 0;
}

}  // namespace nxtloop::daemon
