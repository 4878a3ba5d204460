#pragma once
// Transparency Layer: the position–force controller of eq. 26. A PD controller at the slave tracks
// the master's position; the measured interaction force at the slave is the master's desired force.
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

struct TransparencyGains {
  JointVector slave_stiffness;  // k_ps per joint, N/m (N·m/rad)
  JointVector slave_damping;    // k_ds per joint, N·s/m
  JointVector force_scale;      // master force = force_scale * measured interaction force (1 = eq. 26)
  JointVector position_scale;   // slave reference = position_scale * master position (1 = eq. 26), > 0

  // Gains for `joints` joints, all equal: Table I has k_ps = 100, k_ds = 10.
  static TransparencyGains uniform(int joints, double stiffness, double damping);
  void validate(int joints, const std::string& where = "transparency") const;
  // Same joints, same gains (Eigen's == needs equal sizes: they are compared first).
  friend bool operator==(const TransparencyGains& a, const TransparencyGains& b) noexcept {
    auto same = [](const JointVector& x, const JointVector& y) { return x.size() == y.size() && x == y; };
    return same(a.slave_stiffness, b.slave_stiffness) && same(a.slave_damping, b.slave_damping) &&
           same(a.force_scale, b.force_scale) && same(a.position_scale, b.position_scale);
  }
};

struct TransparencyRequest {
  JointVector master;
  JointVector slave;
};

class TransparencyLayer {
 public:
  TransparencyLayer(int joints, const TransparencyGains& gains);

  // Real-time. Where the master's position asks the slave to be: position_scale * master position
  // (the one place motion scaling happens). The station's gate (engage_gate.hpp) aligns the
  // slave to this target, so engaging with a scale steps nothing.
  [[nodiscard]] const JointVector& slave_target(const JointVector& master_position) noexcept;
  // Real-time. The slave's PD towards `slave_reference` (the target once engaged; a hold point or
  // the align path before) and the master's force from the measured interaction force.
  [[nodiscard]] const TransparencyRequest& step(const JointVector& slave_reference,
                                                const JointVector& slave_position,
                                                const JointVector& slave_velocity,
                                                const JointVector& interaction_force) noexcept;
  void set_gains(const TransparencyGains& gains);
  void set_gains_unchecked(const TransparencyGains& gains) noexcept { gains_ = gains; }  // validated
  [[nodiscard]] const TransparencyGains& gains() const noexcept { return gains_; }

 private:
  int joints_;
  TransparencyGains gains_;
  TransparencyRequest out_;
  JointVector target_;
};

}  // namespace teleop::control
