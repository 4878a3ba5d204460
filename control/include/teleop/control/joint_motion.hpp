#pragma once
// The controller's one record of where each joint was (docs/design.md "Held samples"): per joint
// of one side, the last real sample and the periods since it. A held sample (the joint's feedback
// missed the cycle, so its position is the last real one again) moves nothing; the next real
// sample carries the whole displacement since the last one, over its whole span. The velocity
// estimator, the friction estimator and the passivity layer all read displacement and span from
// here, so they cannot disagree about what moved when (each keeping its own previous position
// read a held sample as a zero step and then a double one).
#include <array>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

// Per joint: true if its position this period is held (not a new measurement).
using HeldMask = std::array<bool, kMaxJoints>;

struct JointMotion {
  JointVector displacement;            // since the joint's previous real sample; 0 while held
  std::array<int, kMaxJoints> span{};  // periods it spans; 0: no new real sample (held, or the first)
  std::array<int, kMaxJoints> held{};  // periods since the last real sample, while held; 0 when fresh
};

class MotionTracker {
 public:
  explicit MotionTracker(int joints) {
    last_.setZero(joints);
    motion_.displacement.setZero(joints);
  }

  // Real-time. `periods`: control periods since the previous call (more than 1 after an
  // overrun). The first call after construction or restart() takes the reference: no motion.
  const JointMotion& update(const JointVector& position, int periods = 1, const HeldMask& held = {}) noexcept {
    const int step = periods < 1 ? 1 : periods;
    for (int i = 0; i < last_.size(); ++i) {
      const auto j = static_cast<std::size_t>(i);
      motion_.displacement[i] = 0.0;
      motion_.span[j] = 0;
      if (!started_) {
        last_[i] = position[i];
        motion_.held[j] = 0;
        continue;
      }
      motion_.held[j] += step;
      if (held[j]) continue;
      motion_.displacement[i] = position[i] - last_[i];
      motion_.span[j] = motion_.held[j];
      motion_.held[j] = 0;
      last_[i] = position[i];
    }
    started_ = true;
    return motion_;
  }
  [[nodiscard]] const JointMotion& motion() const noexcept { return motion_; }
  // A new start: the next update() takes a new reference.
  void restart() noexcept {
    started_ = false;
    motion_.held.fill(0);
  }

 private:
  bool started_ = false;
  JointVector last_;  // each joint's last real sample
  JointMotion motion_;
};

}  // namespace teleop::control
