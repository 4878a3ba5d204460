#include "teleop/control/transparency_layer.hpp"

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

TransparencyGains TransparencyGains::uniform(int joints, double stiffness, double damping) {
  TransparencyGains g;
  g.slave_stiffness = JointVector::Constant(joints, stiffness);
  g.slave_damping = JointVector::Constant(joints, damping);
  g.force_scale = JointVector::Ones(joints);
  g.position_scale = JointVector::Ones(joints);
  return g;
}

void TransparencyGains::validate(int joints, const std::string& where) const {
  for (const auto& [name, v] : {std::pair{"slave_stiffness", &slave_stiffness},
                                std::pair{"slave_damping", &slave_damping},
                                std::pair{"force_scale", &force_scale},
                                std::pair{"position_scale", &position_scale}}) {
    if (v->size() != joints) {
      throw ParameterError(where + "." + name + ": has " + std::to_string(v->size()) +
                           " values, expected one per joint (" + std::to_string(joints) + ")");
    }
    for (int i = 0; i < joints; ++i) {
      require_non_negative(where + "." + name + "[" + std::to_string(i) + "]", (*v)[i]);
    }
  }
  // A scale of 0 would cut the slave loose from the master; a negative one mirrors it (not offered).
  for (int i = 0; i < joints; ++i) require_positive(where + ".position_scale[" + std::to_string(i) + "]", position_scale[i]);
}

TransparencyLayer::TransparencyLayer(int joints, const TransparencyGains& gains) : joints_(joints) {
  require_in_range("joints", joints, 1, kMaxJoints);
  set_gains(gains);
  out_.master.setZero(joints);
  out_.slave.setZero(joints);
  target_.setZero(joints);
}

void TransparencyLayer::set_gains(const TransparencyGains& gains) {
  gains.validate(joints_);
  gains_ = gains;
}

const JointVector& TransparencyLayer::slave_target(const JointVector& master_position) noexcept {
  target_ = gains_.position_scale.cwiseProduct(master_position);
  return target_;
}

const TransparencyRequest& TransparencyLayer::step(const JointVector& slave_reference,
                                                   const JointVector& slave_position,
                                                   const JointVector& slave_velocity,
                                                   const JointVector& interaction_force) noexcept {
  out_.slave = gains_.slave_stiffness.cwiseProduct(slave_reference - slave_position) -
               gains_.slave_damping.cwiseProduct(slave_velocity);
  out_.master = gains_.force_scale.cwiseProduct(interaction_force);
  return out_;
}

}  // namespace teleop::control
