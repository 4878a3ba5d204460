#pragma once
// Role local: both sides of the pair in this teleopd, one control::BilateralController
// (cycle_controller.hpp).
#include "teleop/control/bilateral_controller.hpp"
#include "teleop/daemon/cycle_controller.hpp"

namespace teleop::daemon {

class PairCycle final : public CycleController {
 public:
  // Throws control::ParameterError (start-up boundary) on parameters the controller refuses.
  explicit PairCycle(const control::ControllerParameters& params) : controller_(params) {}

  CycleStep step(control::Measurements& m) noexcept override;
  void zero_torques() noexcept override { controller_.zero_torques(); }
  void restart() noexcept override { controller_.restart(); }
  void start_together() noexcept override { controller_.start_together(); }
  void set_force_error(int joint, double error) noexcept override { controller_.set_force_error(joint, error); }
  void request_engage(bool engage) noexcept override { controller_.request_engage(engage); }
  void request_clutch(bool clutch) noexcept override { controller_.request_clutch(clutch); }
  control::StationState station_state() const noexcept override { return controller_.station_state(); }
  void apply_checked_retune(const control::ControllerParameters& params) noexcept override {
    controller_.apply_checked_retune(params);
  }
  const control::EnergyBookkeeping& energy() const noexcept override { return controller_.energy(); }
  double damping() const noexcept override { return controller_.output().damping; }
  double torque_scale() const noexcept override { return controller_.output().torque_scale; }
  double desired_energy() const noexcept override { return controller_.parameters().tank.desired_energy; }
  double reclaim_bound() const noexcept override;

  [[nodiscard]] const control::BilateralController& controller() const noexcept { return controller_; }

 private:
  control::BilateralController controller_;
};

}  // namespace teleop::daemon
