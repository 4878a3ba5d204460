#pragma once
// How many standard deviations of a measurement's noise every error bound in control/ allows: the
// limiter's displacement error, the velocity errors of its stall reserve, and the energy balance
// bound's noise terms. A Gaussian exceeds 5 sigma with probability 5.7e-7 per draw.
namespace teleop::control {

inline constexpr double kBoundSigmas = 5.0;

}  // namespace teleop::control
