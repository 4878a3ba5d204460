#pragma once
// The books' noise bound of the integration rigs (docs/design.md "The books' noise bound"), for
// the daemon's tests: fed the torques commanded each cycle, it bounds how far the work the tank
// booked can be from the plant's actuator work.
#include <algorithm>
#include <cmath>

#include "teleop/control/joint_vector.hpp"
#include "teleop/sim/plant_model.hpp"

namespace teleop::testing {

// The noise bound on the books. The tank books tau(k-1)·(m(k+1) - m(k)) with m the measured
// positions; the plant's truth is the same with the true positions. Their difference is the
// torques' work on the measurement error e = m - x, summed by parts sum e(k)·(tau(k-2) - tau(k-1))
// plus two end terms; tau(k-1), tau(k-2) do not depend on e(k) (one period of actuation delay), so
// it is zero-mean with a standard deviation of sigma_e·sqrt(sum (d tau)^2). sigma_e is the
// encoder's: AWGN sigma and the quantization step (dithered by that noise) as its step^2/12.
struct TorqueSteps {
  // The torques commanded this cycle (either may be empty: a side with a role has one device).
  void add(const control::JointVector& master, const control::JointVector& slave) {
    if (any && last_master.size() == master.size() && last_slave.size() == slave.size()) {
      sum_squares += (master - last_master).squaredNorm() + (slave - last_slave).squaredNorm();
      sum_abs += (master - last_master).cwiseAbs().sum() + (slave - last_slave).cwiseAbs().sum();
    }
    if (master.size() > 0) max_abs = std::max(max_abs, master.cwiseAbs().maxCoeff());
    if (slave.size() > 0) max_abs = std::max(max_abs, slave.cwiseAbs().maxCoeff());
    last_master = master;
    last_slave = slave;
    any = true;
  }
  // 5 standard deviations of the sum, and the end terms at 5 sigma each.
  [[nodiscard]] double bound(const sim::EncoderModel& encoder) const {
    const double sigma = std::sqrt(encoder.noise_sigma * encoder.noise_sigma +
                                   encoder.quantization_step * encoder.quantization_step / 12.0);
    return 5.0 * sigma * std::sqrt(sum_squares) + 4.0 * 5.0 * sigma * max_abs;
  }
  // Without encoder noise the measurement error is the quantization's alone, deterministic and
  // within one step (the encoder rounds towards minus infinity): the difference is at most
  // step·sum |d tau| plus the two end terms, step·|tau| each.
  [[nodiscard]] double quantization_bound(const sim::EncoderModel& encoder) const {
    return encoder.quantization_step * (sum_abs + 2.0 * max_abs);
  }
  control::JointVector last_master, last_slave;
  double sum_squares = 0.0;
  double sum_abs = 0.0;
  double max_abs = 0.0;
  bool any = false;
};

}  // namespace teleop::testing
