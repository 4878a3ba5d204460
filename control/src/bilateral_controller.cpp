#include "teleop/control/bilateral_controller.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "teleop/control/error_bounds.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

std::string slave_joint(int i) { return "slave joint " + std::to_string(i); }

template <std::size_t... I>
std::array<FrictionEnergyEstimator, kMaxJoints> make_estimators(const ControllerParameters& p,
                                                                std::index_sequence<I...>) {
  // Unused joints get a copy of joint 0's model; they are never updated.
  return {FrictionEnergyEstimator(p.slave_friction[static_cast<int>(I) < p.joints ? I : 0], p.estimator,
                                  p.period_s, slave_joint(static_cast<int>(I)))...};
}

template <std::size_t... I>
std::array<EnergyBalanceBound, kMaxJoints> make_balances(const ControllerParameters& p, std::index_sequence<I...>) {
  auto one = [&p](std::size_t j) {
    const std::size_t used = static_cast<int>(j) < p.joints ? j : 0;
    const FrictionModel& f = p.slave_friction[used];
    EnergyBalanceBound b(p.slave_balance[used], f.noise_sigma, f.quantization_step, p.estimator.window / 2,
                         "passivity.balance " + slave_joint(static_cast<int>(j)));
    b.set_load_unchecked(p.slave_load[used]);
    return b;
  };
  return {one(I)...};
}

}  // namespace

void choose_velocity(const JointVector& estimate, const JointVector& reported, const DriveVelocityMask& use_reported,
                     JointVector& out) noexcept {
  for (int i = 0; i < estimate.size(); ++i) {
    out[i] = use_reported[static_cast<std::size_t>(i)] ? reported[i] : estimate[i];
  }
}

void add_load_compensation(const std::array<LoadModel, kMaxJoints>& load, const JointVector& position,
                           JointVector& torque) noexcept {
  for (int i = 0; i < torque.size(); ++i) torque[i] += load[static_cast<std::size_t>(i)].compensation(position[i]);
}

bool reported_finite(const JointVector& reported, const DriveVelocityMask& use_reported) noexcept {
  for (int i = 0; i < reported.size(); ++i) {
    if (use_reported[static_cast<std::size_t>(i)] && !std::isfinite(reported[i])) return false;
  }
  return true;
}

std::array<double, kMaxJoints> master_position_sigma(const ControllerParameters& p) {
  std::array<double, kMaxJoints> s{};
  for (std::size_t j = 0; j < kMaxJoints; ++j) s[j] = std::hypot(p.master_encoder[j].noise_sigma, p.master_encoder[j].quantization_step);
  return s;
}
std::array<double, kMaxJoints> slave_position_sigma(const ControllerParameters& p) {
  std::array<double, kMaxJoints> s{};
  for (std::size_t j = 0; j < kMaxJoints; ++j) s[j] = std::hypot(p.slave_friction[j].noise_sigma, p.slave_friction[j].quantization_step);
  return s;
}

namespace {

const ControllerParameters& validated(const ControllerParameters& p) {
  p.validate();
  return p;
}

bool all_finite(const JointVector& v) noexcept { return v.allFinite(); }

}  // namespace

std::array<double, kMaxJoints> torque_limits(const std::array<ActuatorModel, kMaxJoints>& side) noexcept {
  std::array<double, kMaxJoints> limit{};
  for (std::size_t j = 0; j < kMaxJoints; ++j) limit[j] = side[j].torque_limit;
  return limit;
}

namespace {


}  // namespace

ControllerParameters ControllerParameters::paper_table1() {
  ControllerParameters p;
  p.joints = 1;
  p.period_s = 1e-3;
  p.gains = TransparencyGains::uniform(1, 100.0, 10.0);  // k_ps, k_ds
  p.tank.desired_energy = 0.1;                           // H_d
  p.tank.damper_gain = 100.0;                            // alpha
  p.slave_friction[0] = FrictionModel{.coulomb = 0.1, .viscous = 2.0,  // b_cs, b_vs
                                      .quantization_step = 9.58e-5, .noise_sigma = 5e-4};
  p.master_encoder[0] = EncoderNoise{.quantization_step = 9.58e-5, .noise_sigma = 5e-4};
  p.slave_balance[0] = BalanceSettings{.mass = 0.1, .conservative_force = 0.0, .force_measured = true};  // m_s
  return p;
}

void DriveVelocityNoise::validate(const std::string& where) const {
  if (!declared) return;
  require_non_negative(where + ".noise_sigma", noise_sigma);
  require_non_negative(where + ".lag", lag_s);
}

void ControllerParameters::validate() const {
  require_in_range("joints", joints, 1, kMaxJoints);
  require_positive("period", period_s);
  require_positive("velocity_cutoff_hz", velocity_cutoff_hz);
  require_non_negative("velocity_slow_cutoff_hz", velocity_slow_cutoff_hz);
  require_in_range("actuation_delay_periods", actuation_delay_periods, 0, 1);
  gains.validate(joints);
  tank.validate();
  estimator.validate("estimator");
  for (int i = 0; i < joints; ++i) slave_friction[static_cast<std::size_t>(i)].validate(slave_joint(i));
  for (int i = 0; i < joints; ++i) slave_balance[static_cast<std::size_t>(i)].validate("passivity.balance " + slave_joint(i));
  for (int i = 0; i < joints; ++i) {
    slave_drive_velocity[static_cast<std::size_t>(i)].validate("drive velocity " + slave_joint(i));
  }
  for (int i = 0; i < joints; ++i) {
    master_load[static_cast<std::size_t>(i)].validate("master joint " + std::to_string(i) + ": load");
    slave_load[static_cast<std::size_t>(i)].validate(slave_joint(i) + ": load");
  }
  stall.validate();
  align.validate();
  for (int i = 0; i < joints; ++i) {
    master_walls[static_cast<std::size_t>(i)].validate("master joint " + std::to_string(i) + " limits");
    slave_walls[static_cast<std::size_t>(i)].validate("slave joint " + std::to_string(i) + " limits");
  }
  for (int i = 0; i < joints; ++i) {
    const auto& e = master_encoder[static_cast<std::size_t>(i)];
    const std::string where = "master encoder " + std::to_string(i);
    require_non_negative(where + ".quantization_step", e.quantization_step);
    require_non_negative(where + ".noise_sigma", e.noise_sigma);
  }
}

MeasurementErrors BilateralController::measurement_errors(const ControllerParameters& p) noexcept {
  MeasurementErrors e;
  // The limiter predicts from the fast path (velocity_estimator.hpp): its noise, and its lag
  // behind the largest acceleration the stall bounds allow.
  auto velocity_error = [&p](double sigma, double step) {
    return kBoundSigmas * VelocityEstimator::noise_sigma(std::hypot(sigma, step), p.period_s, p.velocity_cutoff_hz) +
           p.stall.max_acceleration * VelocityEstimator::lag_s(p.period_s, p.velocity_cutoff_hz);
  };
  for (std::size_t j = 0; j < kMaxJoints; ++j) {
    const auto& me = p.master_encoder[j];
    const auto& se = p.slave_friction[j];
    e.master[j] = displacement_error_bound(me.noise_sigma, me.quantization_step);
    e.slave[j] = displacement_error_bound(se.noise_sigma, se.quantization_step);
    e.master_velocity[j] = velocity_error(me.noise_sigma, me.quantization_step);
    e.slave_velocity[j] = velocity_error(se.noise_sigma, se.quantization_step);
    // A slave drive's own velocity predicts in its place: never less than what its declared
    // error allows (undeclared, nothing more is known than the estimate's).
    if (const auto& d = p.slave_drive_velocity[j]; d.declared) {
      e.slave_velocity[j] =
          std::max(e.slave_velocity[j], kBoundSigmas * d.noise_sigma + p.stall.max_acceleration * d.lag_s);
    }
  }
  return e;
}

SlaveReclaim::SlaveReclaim(const ControllerParameters& params)
    : joints_(params.joints),
      friction_(make_estimators(params, std::make_index_sequence<kMaxJoints>{})),
      balance_(make_balances(params, std::make_index_sequence<kMaxJoints>{})),
      drive_velocity_(params.slave_drive_velocity) {}

void SlaveReclaim::apply_checked_retune(const ControllerParameters& next) noexcept {
  for (int i = 0; i < joints_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    friction_[j].set_model_unchecked(next.slave_friction[j]);
    balance_[j].set_encoder_unchecked(next.slave_friction[j].noise_sigma, next.slave_friction[j].quantization_step);
  }
}

void SlaveReclaim::restart() noexcept {
  for (auto& f : friction_) f.restart();
  for (auto& b : balance_) b.restart();
}

SlaveReclaim::Update SlaveReclaim::update(const JointVector& slave_position, const JointMotion& slave_motion,
                                          const JointVector& slave_velocity, const SideSample& slave,
                                          const VelocityEstimator& velocity_estimator, const JointVector& acting,
                                          const JointVector& interaction_force) noexcept {
  // Reclaim: the running maximum of the smaller of the two lower bounds, per joint.
  double reclaimed = 0.0;
  int binding = 0;
  for (int i = 0; i < joints_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    if (slave_motion.held[j] > 0) continue;  // no new sample: the next real one spans the wait
    (void)friction_[j].update(slave_position[i], std::max(1, slave_motion.span[j]));
    double bound = friction_[j].credited().total();
    if (balance_[j].settings().enabled()) {
      // A drive's own velocity: as declared, or else as noisy and as late as the worst estimate.
      const bool drive = slave.drive_velocity[j];
      const DriveVelocityNoise& declared = drive_velocity_[j];
      const double sigma = !drive            ? velocity_estimator.noise_sigma(i)
                           : declared.declared ? declared.noise_sigma
                                               : velocity_estimator.largest_noise_sigma(i);
      const double lag = !drive            ? velocity_estimator.lag_s(i)
                         : declared.declared ? declared.lag_s
                                             : velocity_estimator.largest_lag_s();
      const double balance = balance_[j].update(BalanceSample{.position = slave_position[i],
                                                              .velocity = slave_velocity[i],
                                                              .velocity_sigma = sigma,
                                                              .velocity_lag_s = lag,
                                                              .applied_torque = acting[i],
                                                              .force = interaction_force[i]});
      binding += bound <= balance ? 1 : 0;
      bound = std::min(bound, balance);
    } else {
      ++binding;
    }
    if (bound > credited_[j]) {
      reclaimed += bound - credited_[j];
      credited_[j] = bound;
    }
  }
  return Update{.reclaimed = reclaimed, .model_bound_binding = binding};
}

BilateralController::BilateralController(const ControllerParameters& params)
    : params_(validated(params)),
      master_motion_(params.joints),
      slave_motion_(params.joints),
      master_velocity_(params.joints, params.period_s, params.velocity_cutoff_hz, params.velocity_slow_cutoff_hz,
                       master_position_sigma(params), "master velocity"),
      slave_velocity_(params.joints, params.period_s, params.velocity_cutoff_hz, params.velocity_slow_cutoff_hz,
                      slave_position_sigma(params), "slave velocity"),
      transparency_(params.joints, params.gains),
      passivity_(params.joints, params.period_s, params.tank, params.actuation_delay_periods, params.actuators,
                 measurement_errors(params), params.stall),
      reclaim_(params),
      gate_(params.joints, params.align) {
  gate_.set_gains(params.gains.slave_stiffness, params.gains.slave_damping);
  for (JointVector* v : {&out_.master_torque, &out_.slave_torque, &out_.master_velocity, &out_.slave_velocity,
                         &predicting_master_velocity_, &predicting_slave_velocity_, &master_request_, &slave_request_}) {
    v->setZero(params.joints);
  }
}

ControllerParameters with_tunables_of(const ControllerParameters& base, const ControllerParameters& tunables) {
  ControllerParameters p = base;
  p.gains = tunables.gains;
  p.gains.position_scale = base.gains.position_scale;  // fixed: a new scale would step the slave's reference
  p.tank = tunables.tank;
  p.tank.initial_energy = base.tank.initial_energy;  // the level is running state: it matters at start only
  p.slave_friction = tunables.slave_friction;
  return p;
}

std::vector<std::string> fixed_parameter_changes(const ControllerParameters& a, const ControllerParameters& b) {
  std::vector<std::string> changed;
  auto note = [&](bool differs, const char* key) {
    if (differs) changed.emplace_back(key);
  };
  note(a.joints != b.joints, "joints");
  note(a.period_s != b.period_s, "rate_hz");
  note(a.velocity_cutoff_hz != b.velocity_cutoff_hz, "velocity.cutoff_hz");
  note(a.velocity_slow_cutoff_hz != b.velocity_slow_cutoff_hz, "velocity.slow_cutoff_hz");
  note(a.actuation_delay_periods != b.actuation_delay_periods, "actuation delay");
  const auto& ea = a.estimator;
  const auto& eb = b.estimator;
  const std::size_t before = changed.size();
  note(ea.kind != eb.kind, "passivity.estimator.kind");
  note(ea.window != eb.window, "passivity.estimator.window");
  note(ea.noise_margin != eb.noise_margin, "passivity.estimator.noise_margin");
  note(ea.windows != eb.windows || ea.window_count != eb.window_count, "passivity.estimator.windows");
  note(ea.confidence != eb.confidence, "passivity.estimator.confidence");
  note(ea.tolerance != eb.tolerance, "passivity.estimator.tolerance");
  // Any other estimator setting (operator== = default: one added later cannot be missed here).
  note(changed.size() == before && ea != eb, "passivity.estimator");
  note(a.slave_balance != b.slave_balance, "passivity.balance");
  note(a.actuators != b.actuators, "devices (torque step and limit)");
  note(a.stall != b.stall, "safety (drive deadline, max velocity, max acceleration)");
  note(a.master_encoder != b.master_encoder, "passivity.master_encoder");
  note(a.master_walls != b.master_walls || a.slave_walls != b.slave_walls, "devices (limits)");
  note(a.slave_drive_velocity != b.slave_drive_velocity, "devices (velocity_noise_sigma, velocity_lag_ms)");
  note(a.master_load != b.master_load || a.slave_load != b.slave_load, "devices (load)");
  note(a.tank.initial_energy != b.tank.initial_energy, "passivity.tank.initial_energy");
  const auto& sa = a.gains.position_scale;
  const auto& sb = b.gains.position_scale;
  note(sa.size() != sb.size() || sa != sb, "transparency.position_scale");
  // What the names above miss (a field added later, or one like master_encoder_from_slave): the
  // partition decides, and anything outside its tunables is fixed.
  note(changed.empty() && with_tunables_of(a, b) != b, "a parameter that needs a restart");
  return changed;
}

void BilateralController::check_retune(const ControllerParameters& current, const ControllerParameters& next) {
  next.validate();
  const auto changed = fixed_parameter_changes(current, next);
  if (!changed.empty()) {
    std::string keys;
    for (const auto& k : changed) keys += (keys.empty() ? "" : ", ") + k;
    throw ParameterError("retune: " + keys + " cannot change while running");
  }
}

void BilateralController::apply_checked_retune(const ControllerParameters& next) noexcept {
  transparency_.set_gains_unchecked(next.gains);
  gate_.set_gains(next.gains.slave_stiffness, next.gains.slave_damping);
  passivity_.set_settings_unchecked(next.tank);
  passivity_.set_measurement_errors(measurement_errors(next));
  slave_velocity_.set_position_sigma(slave_position_sigma(next));
  reclaim_.apply_checked_retune(next);
  params_ = next;
}

void BilateralController::retune(const ControllerParameters& params) {
  check_retune(params_, params);
  apply_checked_retune(params);
}

void BilateralController::zero_torques() noexcept {
  passivity_.zero_applied_torques();
  out_.master_torque.setZero();
  out_.slave_torque.setZero();
}

void BilateralController::restart() noexcept {
  master_motion_.restart();
  slave_motion_.restart();
  master_velocity_.restart();
  slave_velocity_.restart();
  passivity_.restart();
  reclaim_.restart();
  gate_.restart();
  out_.master_torque.setZero();
  out_.slave_torque.setZero();
}

StepStatus BilateralController::step(const Measurements& in) noexcept {
  const bool finite = all_finite(in.master_position) && all_finite(in.slave_position) &&
                      all_finite(in.interaction_force) &&
                      reported_finite(in.master_velocity, in.master.drive_velocity) &&
                      reported_finite(in.slave_velocity, in.slave.drive_velocity);
  if (!finite) {
    zero_torques();
    return StepStatus::non_finite_input;
  }

  const JointMotion& master_motion = master_motion_.update(in.master_position, in.periods_elapsed, in.master.held);
  const JointMotion& slave_motion = slave_motion_.update(in.slave_position, in.periods_elapsed, in.slave.held);
  const JointVector& vm = master_velocity_.update(master_motion);
  const JointVector& vs = slave_velocity_.update(slave_motion);
  choose_velocity(vm, in.master_velocity, in.master.drive_velocity, out_.master_velocity);
  choose_velocity(vs, in.slave_velocity, in.slave.drive_velocity, out_.slave_velocity);
  choose_velocity(master_velocity_.fast_velocity(), in.master_velocity, in.master.drive_velocity, predicting_master_velocity_);
  choose_velocity(slave_velocity_.fast_velocity(), in.slave_velocity, in.slave.drive_velocity, predicting_slave_velocity_);

  // The slave tracks the station's reference: the master once engaged, a hold point or the align
  // path before (engage_gate.hpp); the master feels the slave only once engaged.
  const double dt = params_.period_s * std::max(1, in.periods_elapsed);
  const JointVector& reference = gate_.step(transparency_.slave_target(in.master_position), in.slave_position, dt);
  const TransparencyRequest& request =
      transparency_.step(reference, in.slave_position, out_.slave_velocity, in.interaction_force);
  if (gate_.engaged()) {
    master_request_ = request.master;
  } else {
    master_request_ = -params_.align.master_damping * out_.master_velocity;
  }
  // The loads' feed-forward and the walls join the request: booked and limited like the rest of it.
  slave_request_ = request.slave;
  add_load_compensation(params_.master_load, in.master_position, master_request_);
  add_load_compensation(params_.slave_load, in.slave_position, slave_request_);
  add_wall_torques(params_.master_walls, in.master_position, out_.master_velocity,
                   torque_limits(params_.actuators.master), master_request_);
  add_wall_torques(params_.slave_walls, in.slave_position, out_.slave_velocity,
                   torque_limits(params_.actuators.slave), slave_request_);

  const SlaveReclaim::Update reclaim =
      reclaim_.update(in.slave_position, slave_motion, out_.slave_velocity, in.slave, slave_velocity_,
                      passivity_.slave_torque_in_effect(), in.interaction_force);
  const double reclaimed = reclaim.reclaimed;
  out_.model_bound_binding = reclaim.model_bound_binding;
  out_.reclaimed_this_step = reclaimed;

  const PassivityOutput& p = passivity_.step(PassivityInput{
      .master_motion = &master_motion,
      .slave_motion = &slave_motion,
      .master_velocity = &predicting_master_velocity_,
      .slave_velocity = &predicting_slave_velocity_,
      .master_request = &master_request_,
      .slave_request = &slave_request_,
      .reclaimed_energy = reclaimed,
      .damper_velocity = &out_.master_velocity,
      .master_late = &in.master.command_late,
      .slave_late = &in.slave.command_late,
  });
  out_.damping = p.damping;
  out_.torque_scale = p.torque_scale;
  out_.saturated = p.saturated;
  if (!all_finite(p.master_torque) || !all_finite(p.slave_torque)) {
    zero_torques();
    return StepStatus::non_finite_output;
  }
  out_.master_torque = p.master_torque;
  out_.slave_torque = p.slave_torque;
  return StepStatus::ok;
}

}  // namespace teleop::control
