// SPDX-License-Identifier: GPL-3.0-or-later
// A controller chosen at run time: error and rate in, command out, the interface the
// orientation and path laws call every cycle (`OrientationLaw<AnyController>`,
// `PathTracker<AnyController>`). Three kinds implement it: the paper's fuzzy PD (here), the
// linear PID (here) and a fuzzy system read from an FLL or FIS file (fuzzylite_controller.hpp).
//
// What a controller is fed and what it answers (control/README.md section 7):
//   e  the error the law computes, degrees in [-180, 180]: the heading error (orientation), the
//      bearing of the waypoint less the robot's heading (path); under the compensated law, the
//      error predicted to when the command acts (the CSV's error_in_deg column);
//   r  its rate: degrees a second under the compensated law, degrees a sample under the
//      paper's (the CSV's rate column);
//   u  motor power (orientation: left = +u, right = -u, clamped to +-Pmax) or the turn rate w
//      in degrees a second (path, clamped to +-L); the CSV's u_ctl column is the answer before
//      the law's limits, u after them.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include "control/fuzzy_pd.hpp"
#include "control/linear_pid.hpp"

namespace nxtloop::control {

class Controller {
 public:
  virtual ~Controller() = default;
  // One cycle. Must not allocate, block or throw: it runs on the loop's deadline.
  virtual double operator()(double e, double r) noexcept = 0;
  // Forget the past (a PID's integral): a new run, or the law's reset.
  virtual void reset() noexcept {}
  virtual std::unique_ptr<Controller> clone() const = 0;
  // Answers that were not a number, replaced by 0 (a file's system outside its rules).
  virtual std::uint64_t not_a_number() const noexcept { return 0; }
};

class FuzzyPdController final : public Controller {
 public:
  explicit FuzzyPdController(FuzzyPdParams params, FuzzyPdMethod method = FuzzyPdMethod::ClosedForm) noexcept
      : fpd_(params, method) {}
  double operator()(double e, double r) noexcept override { return fpd_(e, r); }
  std::unique_ptr<Controller> clone() const override { return std::make_unique<FuzzyPdController>(*this); }

 private:
  FuzzyPd fpd_;
};

class PidController final : public Controller {
 public:
  explicit PidController(PidParams params) noexcept : pid_(params) {}
  double operator()(double e, double r) noexcept override { return pid_(e, r); }
  void reset() noexcept override { pid_.reset(); }
  std::unique_ptr<Controller> clone() const override { return std::make_unique<PidController>(*this); }

 private:
  LinearPid pid_;
};

// The PD that the fuzzy PD is near the origin: inside the square, with |E| and |R| small,
// u* = Gu H (Ge e + Gr r) / (4 L), so Kp = Gu H Ge / 4L and Kd = Gu H Gr / 4L (Ki = 0). The
// PID's default in a comparison: the same controller for small errors, linear for large ones.
inline PidParams linear_equivalent(const FuzzyPdParams& p, double out_limit) noexcept {
  const double k = p.Gu * p.H / (4.0 * p.L);
  return PidParams{k * p.Ge, 0.0, k * p.Gr, -out_limit, out_limit};
}

// A value type holding any Controller (copied by clone), for the laws' template parameter.
class AnyController {
 public:
  AnyController() : AnyController(FuzzyPdParams{}) {}
  // The fuzzy PD with these parameters.
  explicit AnyController(const FuzzyPdParams& p) : c_(std::make_unique<FuzzyPdController>(p)) {}
  explicit AnyController(std::unique_ptr<Controller> c) noexcept : c_(std::move(c)) {}
  AnyController(const AnyController& o) : c_(o.c_->clone()) {}
  AnyController& operator=(const AnyController& o) {
    if (this != &o) c_ = o.c_->clone();
    return *this;
  }
  AnyController(AnyController&&) noexcept = default;
  AnyController& operator=(AnyController&&) noexcept = default;

  double operator()(double e, double r) noexcept { return (*c_)(e, r); }
  void reset() noexcept { c_->reset(); }
  Controller& get() noexcept { return *c_; }
  const Controller& get() const noexcept { return *c_; }

 private:
  std::unique_ptr<Controller> c_;
};

}  // namespace nxtloop::control
