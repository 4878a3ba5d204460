#pragma once
// Closes the loop CalibrationController <-> the emulator's plant (the slave device of a
// PlantModel, its encoder's quantization and noise), in lockstep and faster than real time, the
// way teleop-sim's experiments drive it: the torque computed at a sample acts during the next
// period (as over CANopen CST).
#include <cstdint>

#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/calibration_fit.hpp"
#include "teleop/sim/experiments.hpp"
#include "teleop/sim/plant.hpp"

namespace teleop::sim::testing {

struct CalibrationRun {
  control::CalibrationResult result;
  control::CalibrationStatus status;  // the last
  double device_time_s = 0.0;
  std::vector<control::CalibrationSample> record;
  std::vector<control::CalibrationSegmentPlan> plan;
};

inline PlantModel calibration_plant(DeviceModel slave) {
  PlantModel m = PlantModel::paper_table1();
  m.slave = slave;
  m.wall.enabled = false;
  m.user.amplitude = 0.0;
  return m;
}

// held_of_three: of every three samples, this many are held (the feedback missed: the controller
// sees the last real position and records nothing), as on a loaded host.
inline CalibrationRun run_calibration(const PlantModel& model, const control::CalibrationSettings& settings,
                                      std::uint64_t seed, double period_s = 1e-3, int held_of_three = 0) {
  control::CalibrationController controller(settings, period_s);
  Plant plant(model);
  Encoder encoder(model.encoder, derive_seed(seed, 1));
  control::JointVector zero = control::JointVector::Zero(model.joints);
  control::JointVector applied = zero;
  CalibrationRun run;
  const long limit = static_cast<long>(control::CalibrationController::planned_duration_s(settings) / period_s) + 10;
  double last_real = encoder.measure(plant.slave_position()[0]);
  for (long k = 0; k < limit; ++k) {
    const bool held = k % 3 < held_of_three;
    if (!held) last_real = encoder.measure(plant.slave_position()[0]);
    run.status = controller.step(last_real, plant.interaction_force()[0], 1, held);
    plant.advance(zero, applied, period_s);  // the torque of the previous sample acts now
    applied[0] = run.status.torque;
    if (run.status.finished()) break;
  }
  run.device_time_s = controller.elapsed_s();
  run.record = controller.record();
  run.plan.assign(controller.plan().begin(), controller.plan().begin() + controller.segment_count());
  control::CalibrationFitInput in;
  in.samples = run.record;
  in.plan = run.plan;
  in.period_s = period_s;
  in.quantization_step = model.encoder.quantization_step;
  in.contact_force = settings.contact_force;
  in.gravity = settings.gravity;
  in.travel_min = settings.travel_min;
  in.travel_max = settings.travel_max;
  run.result = control::analyse_calibration(in);
  return run;
}

// The settings the accuracy tests use: a 0.3 m window around the start, 0.4 m/s, 3 N.
inline control::CalibrationSettings calibration_settings() {
  control::CalibrationSettings s;
  s.travel_min = -0.15;
  s.travel_max = 0.15;
  s.max_velocity = 0.4;
  s.max_torque = 3.0;
  return s;
}

}  // namespace teleop::sim::testing
