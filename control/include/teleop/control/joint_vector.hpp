#pragma once
// Fixed-capacity joint vectors: N degrees of freedom (N <= kMaxJoints) without heap storage, so that
// the control step can resize and copy them freely without allocating.
#include <Eigen/Core>

namespace teleop::control {

inline constexpr int kMaxJoints = 8;

using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1>;

}  // namespace teleop::control
