#pragma once
// The analysis of a calibration record (calibration_controller.hpp), off the real-time cycle.
//
// Standstill: the encoder noise sigma from the detrended positions, with a one-sided upper
// confidence bound (chi-square, with the sample count reduced by the lag-1 autocorrelation), the
// quantization step, whether sigma is below one count (quantization-dominated: the bound is then
// at least half a count, since noise that never crosses a count boundary is not seen), the drift;
// and where the drive reports its velocity, the RMS of its error against the positions' drift
// (bias included), bounded the same way, for the axis's velocity_noise_sigma (none offered below
// one 0x606C unit: nothing of the error is seen at rest).
//
// Friction: per segment (velocity level, direction) after settling, the mean torque and its
// standard error from batch means (consecutive samples are correlated through the loop: the naive
// sigma/sqrt(n) is too small); then the weighted least-squares fit
//     tau = I+ [v > 0] - I- [v < 0] + b_v v
// with one-sided lower bounds (Student t; the covariance scaled up by the Birge ratio when the
// residuals exceed their errors). Segments at the low-velocity end that lie significantly above
// the fit are the Stribeck region: left out of the fit, they give the breakaway. Segments with
// contact on the force sensor are excluded. Ripple is the torque's variation with position.
//
// What is written: coulomb = the lower bound of the sliding friction over both directions and the
// whole velocity range (min of the two intercepts' bounds, lowered to any segment significantly
// below the fit, less a significant ripple amplitude); coulomb_negative = I-'s own bound, viscous =
// b_v's bound, noise_sigma = sigma's upper bound. Torque alone cannot tell a constant force from
// asymmetric friction: both shift the intercepts; the notes say so.
//
// Load (load_model.hpp): read with the friction taken as symmetric, so that at one position the
// mean of the two directions' torques is the load and half their difference the Coulomb friction.
// Per segment and position bin, the mean torque is fitted by least squares on
//     tau = F sign(v) + b v - (offset + c1 sin q + c2 cos q)
// (the gravity columns only with `gravity` and a travel of kCalibrationGravityMinTravel at least),
// amplitude = hypot(c1, c2), phase = atan2(c2, c1). Its error_bound is to hold everywhere on the
// window (the energy balance relies on it pointwise): the 95 % simultaneous band of the fitted
// curve, largest on the window, plus the largest residual of the measured load profile (what the
// model does not follow, an unfitted gravity term included).
#include <span>
#include <string>
#include <vector>

#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/load_model.hpp"

namespace teleop::control {

// Quantiles, for the bounds (accurate to well below 1 % for the degrees of freedom used here).
[[nodiscard]] double normal_quantile(double p) noexcept;
[[nodiscard]] double student_t_quantile(double p, double dof) noexcept;
[[nodiscard]] double chi_square_quantile(double p, double dof) noexcept;  // Wilson–Hilferty

// A segment's mean torque and its standard error come from batch means: at least this many
// batches of this many settled samples, or the segment is left out of the fit (too_short). The
// controller keeps a level going until each direction has them (calibration_controller.hpp).
inline constexpr int kCalibrationMinBatches = 5;
inline constexpr int kCalibrationBatchSamples = 50;
inline constexpr int kCalibrationMinSegmentSamples = kCalibrationMinBatches * kCalibrationBatchSamples;

// The gravity term's fit needs calibration.travel to span this much (rad): over a narrower span
// sin and cos are nearly a line in q, which the offset and friction absorb, and amplitude and
// phase are not determined (docs/design.md "Gravity and constant loads").
inline constexpr double kCalibrationGravityMinTravel = 0.5;

struct CalibrationFitInput {
  std::span<const CalibrationSample> samples;
  std::span<const CalibrationSegmentPlan> plan;  // the controller's, segment_count() of them
  double period_s = 1e-3;
  double quantization_step = 0.0;  // one count in joint units: 1 / (counts_per_unit |gear_ratio|); 0 = unknown
  double velocity_quantization_step = 0.0;  // one 0x606C unit in joint units per s; 0 = unknown
  double contact_force = 0.05;     // |force| above this in a segment: excluded
  double confidence = 0.95;        // of each one-sided bound
  bool gravity = false;            // fit the load's gravity term (calibration.gravity)
  // The window the load's error_bound holds on (calibration.travel); max <= min: the positions seen.
  double travel_min = 0.0;
  double travel_max = 0.0;
};

// A finished calibration as the fit takes it: the controller's record, its plan and its contact
// threshold, with the axis's period and quantization step.
[[nodiscard]] CalibrationFitInput fit_input(const CalibrationController& calibration, double period_s,
                                            double quantization_step, double velocity_quantization_step = 0.0) noexcept;

struct Estimate {
  double estimate = 0.0;
  double bound = 0.0;           // lower bound (friction) or upper bound (noise)
  double standard_error = 0.0;
};

struct NoiseResult {
  Estimate sigma;               // m or rad; bound = upper
  double quantization_step = 0.0;
  bool quantization_dominated = false;
  double drift = 0.0;           // m/s over the standstill
  double drift_standard_error = 0.0;
  double lag1_correlation = 0.0;
  double effective_samples = 0.0;
  long samples = 0;
  // The drive's own velocity at standstill: the RMS of its error against the drift (m/s or rad/s;
  // bound = upper); drive_velocity_samples 0 when it reported none; quantization-dominated: below
  // one 0x606C unit, nothing to offer.
  Estimate drive_velocity_sigma;
  long drive_velocity_samples = 0;
  bool drive_velocity_quantization_dominated = false;
  // Histogram of the detrended positions, for the plot: bin centres and counts.
  std::vector<double> histogram_centre;
  std::vector<long> histogram_count;
};

struct SegmentResult {
  int index = 0;
  double velocity = 0.0;           // commanded (the fit's regressor), signed
  double measured_velocity = 0.0;  // least-squares slope of the positions
  double mean_torque = 0.0;
  double standard_error = 0.0;     // batch means
  long samples = 0;
  int batches = 0;
  double max_force = 0.0;
  bool contact = false;            // excluded: the force sensor read contact
  bool too_short = false;          // excluded: fewer than 5 batches of samples
  bool stribeck = false;           // above the fit at the low-velocity end: not in the fit
  bool in_fit = false;
  double residual = 0.0;           // mean torque - fit, for those in or near the fit
};

struct RippleResult {
  double amplitude = 0.0;   // N: sqrt(2 cov(forward, backward profile)), a sinusoid's amplitude
  double depth = 0.0;       // N: the profile's deepest dip below its mean (what the written value gives up)
  bool significant = false;  // the two directions' profiles correlate (1 % level)
  std::vector<double> position;  // bin centres
  std::vector<double> residual;  // mean friction magnitude - fit, per bin
};

struct FrictionFit {
  Estimate coulomb_positive;  // I+
  Estimate coulomb_negative;  // I-
  Estimate viscous;           // b_v
  double breakaway_positive = 0.0;  // 0: no Stribeck region seen
  double breakaway_negative = 0.0;
  double stribeck_below = 0.0;      // |v| of the fastest Stribeck segment, 0 if none
  double dof = 0.0;
  double birge_ratio = 1.0;
  bool asymmetric = false;          // I+ and I- differ significantly
};

struct LoadFit {
  bool fitted = false;   // enough segment bins in both directions for the fit
  bool gravity = false;  // the gravity term is in it
  bool written = false;  // offered for the axis: gravity fitted, or an offset beyond 2 standard errors
  Estimate offset, amplitude, phase;  // estimate and standard error (no bound)
  double symmetric_coulomb = 0.0;     // F, the friction as the load fit reads it
  double band = 0.0;     // the 95 % simultaneous band's half-width, largest on the window
  double spread = 0.0;   // the load profile's largest |residual| against the model
  double span = 0.0;     // of the positions fitted
  double window_min = 0.0, window_max = 0.0;  // where error_bound holds
  int observations = 0;  // segment bins fitted
  LoadModel model;       // as written: error_bound = band + spread
};

struct WrittenFriction {
  double coulomb = 0.0;
  double coulomb_negative = 0.0;
  double viscous = 0.0;
  double noise_sigma = 0.0;
  double quantization_step = 0.0;
};

struct CalibrationResult {
  bool ok = false;            // false: `failure` says why (too few segments, ...); nothing to write
  std::string failure;
  NoiseResult noise;
  std::vector<SegmentResult> segments;
  FrictionFit fit;
  RippleResult ripple;
  WrittenFriction written;
  LoadFit load;
  std::vector<std::string> notes;  // ambiguity, quantization, drift, contact, Stribeck, ripple
};

// Never throws for bad data: a record that cannot be fitted gives ok = false and the reason.
[[nodiscard]] CalibrationResult analyse_calibration(const CalibrationFitInput& input);

}  // namespace teleop::control
