#pragma once
// teleopd calibrate (issue 11): a calibration controller per axis in place of the teleoperation's
// controller, behind the same start-up, safety checks and stops (cycle_controller.hpp). The
// checks that apply to axes moving on their own: the drives', non-finite values and
// safety.max_velocity on each calibrated joint's filtered velocity; not the tank (the
// calibration's torques are not booked) nor the master-slave position error (the sides move
// apart on purpose).
//
// It stands in for the teleoperation's controller (`base`, which it does not step): the tank, the
// retunes, the telemetry's damping are still that one's.
#include <array>
#include <atomic>
#include <cstddef>
#include <vector>

#include "teleop/control/calibration_controller.hpp"
#include "teleop/daemon/cycle_controller.hpp"
#include "teleop/daemon/seqlock.hpp"

namespace teleop::daemon {

class CalibrationCycle final : public CycleController {
 public:
  // One of this teleopd's axes (Teleoperation's order: master axes, then slave axes).
  struct Axis {
    bool master = true;
    int joint = 0;
    control::CalibrationController* controller = nullptr;  // null: the axis holds zero torque
  };
  // Not real-time. The controllers and `base` outlive it. `force_sensor`: the slave's axes get
  // the sensor's force.
  CalibrationCycle(std::vector<Axis> axes, int joints, bool force_sensor, CycleController& base);

  CycleStep step(control::Measurements& m) noexcept override;
  // Publishes whether every calibrated axis is done or stopped.
  void after_send() noexcept override { finished_.store(step_finished_, std::memory_order_release); }
  // A safe stop ends the calibration (it is not resumed by enable: its record would have a gap).
  void zero_torques() noexcept override;
  void restart() noexcept override { base_.restart(); }
  void apply_checked_retune(const control::ControllerParameters& params) noexcept override {
    base_.apply_checked_retune(params);
  }
  const control::EnergyBookkeeping& energy() const noexcept override { return base_.energy(); }
  double damping() const noexcept override { return base_.damping(); }
  double torque_scale() const noexcept override { return base_.torque_scale(); }

  // Any thread.
  [[nodiscard]] bool finished() const noexcept { return finished_.load(std::memory_order_acquire); }
  // The last status of axis `axis`'s calibration (a copy the cycle publishes).
  [[nodiscard]] control::CalibrationStatus status(std::size_t axis) const noexcept;

 private:
  std::vector<Axis> axes_;
  int joints_;
  bool force_sensor_;
  CycleController& base_;
  control::JointVector master_torque_, slave_torque_;
  std::array<double, control::kMaxJoints> positions_{}, master_velocity_{}, slave_velocity_{};
  bool step_finished_ = false;
  std::atomic<bool> finished_{false};
  // Each axis's last status, for other threads, under a seqlock.
  Seqlock<std::vector<control::CalibrationStatus>> status_;
};

}  // namespace teleop::daemon
