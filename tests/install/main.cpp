// Links the installed control, drivers and config libraries and runs one control step.
#include <cstdio>

#include <teleop/config/teleopd_config.hpp>
#include <teleop/control/bilateral_controller.hpp>
#include <teleop/drivers/canopen/codec.hpp>

int main() {
  teleop::control::BilateralController controller(teleop::control::ControllerParameters::paper_table1());
  teleop::control::Measurements m;
  m.master_position = teleop::control::JointVector::Constant(1, 0.01);
  m.slave_position = teleop::control::JointVector::Zero(1);
  m.interaction_force = teleop::control::JointVector::Zero(1);
  const bool ok = controller.step(m) == teleop::control::StepStatus::ok;
  const auto sync = teleop::drivers::canopen::encode_sync();
  const auto config = teleop::config::default_teleopd_config();
  std::printf("control step %s, SYNC id 0x%03X, default config %d joint(s)\n", ok ? "ok" : "FAILED",
              static_cast<unsigned>(sync.id), config.controller.joints);
  return ok && sync.id == 0x080 ? 0 : 1;
}
