// The calibration's analysis of one axis: the noise (encoder and drive velocity), the segments'
// friction fit (weighted least squares with Stribeck and contact screening), the ripple, and the
// conservative bounds written. Above 500 lines because the steps share the segment records and
// their notes; each is a function of its own, tested through analyse_calibration.
#include "teleop/control/calibration_fit.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <numeric>

namespace teleop::control {
namespace {

constexpr int kMaxBatches = 20;
constexpr int kMinBatches = kCalibrationMinBatches;
constexpr int kMinBatchSamples = kCalibrationBatchSamples;
constexpr double kSignificant = 2.0;  // standard errors: a Stribeck segment, an asymmetry, a low segment
constexpr int kRippleBins = 100;  // 3 mm over a 0.3 m window: finer than a cogging period

std::string fmt(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0) {
  char text[256];
  std::snprintf(text, sizeof text, format, a, b, c, d);
  return text;
}

struct Line {
  double intercept = 0.0, slope = 0.0, residual_variance = 0.0, sxx = 0.0;
};

// Least-squares line y = intercept + slope (x - mean x).
Line fit_line(std::span<const double> x, std::span<const double> y) {
  const auto n = static_cast<double>(x.size());
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  Line l;
  l.slope = sxx > 0.0 ? sxy / sxx : 0.0;
  l.intercept = my;
  l.sxx = sxx;
  double ss = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = y[i] - my - l.slope * (x[i] - mx);
    ss += r * r;
  }
  l.residual_variance = x.size() > 2 ? ss / (n - 2.0) : 0.0;
  return l;
}

// A sigma from the residuals of a fit of `fitted` parameters (0: about a known value), with its
// one-sided upper bound: chi-square on the sample count reduced by the residuals' lag-1
// autocorrelation, less the parameters fitted.
struct NoiseBound {
  Estimate sigma;
  double lag1_correlation = 0.0, effective_samples = 0.0;
};
NoiseBound noise_bound(const std::vector<double>& residuals, int fitted, double confidence) {
  double ss = 0.0, lag = 0.0;
  for (std::size_t i = 0; i < residuals.size(); ++i) {
    ss += residuals[i] * residuals[i];
    if (i > 0) lag += residuals[i] * residuals[i - 1];
  }
  NoiseBound r;
  const auto n = static_cast<double>(residuals.size());
  r.lag1_correlation = ss > 0.0 ? lag / ss : 0.0;
  const double rho = std::clamp(r.lag1_correlation, 0.0, 0.99);
  r.effective_samples = n * (1.0 - rho) / (1.0 + rho);
  const double s2 = ss / (n - fitted);
  const double dof = std::max(1.0, r.effective_samples - fitted);
  r.sigma.estimate = std::sqrt(s2);
  r.sigma.standard_error = r.sigma.estimate / std::sqrt(2.0 * dof);
  r.sigma.bound = std::sqrt(dof * s2 / chi_square_quantile(1.0 - confidence, dof));
  return r;
}

// The noise of y about its least-squares line through (t, y).
struct NoiseAboutLine {
  Line line;
  std::vector<double> residuals;
  NoiseBound noise;
};
NoiseAboutLine noise_about_line(const std::vector<double>& t, const std::vector<double>& y, double confidence) {
  NoiseAboutLine r;
  r.line = fit_line(t, y);
  const double mt = std::accumulate(t.begin(), t.end(), 0.0) / static_cast<double>(t.size());
  r.residuals.resize(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) r.residuals[i] = y[i] - r.line.intercept - r.line.slope * (t[i] - mt);
  r.noise = noise_bound(r.residuals, 2, confidence);
  return r;
}

// The drive's reported velocity over the standstill (held periods left out): the RMS of its error
// against the joint's true velocity there (`truth`: a significant drift, else 0), so that a bias
// counts as much as noise does (the balance adds 5 sigma to |v|: a bias against the motion
// understates the kinetic energy just as noise would). Upper bound: chi-square on the sample count
// reduced by the lag-1 autocorrelation of that error (noise_bound). Below one 0x606C unit nothing
// is seen of the error at rest.
void analyse_drive_velocity(const CalibrationFitInput& in, double truth, NoiseResult& r,
                            std::vector<std::string>& notes) {
  std::vector<double> e;
  for (const auto& s : in.samples) {
    if (s.segment < 0 && s.settled && !s.held && std::isfinite(s.drive_velocity)) e.push_back(s.drive_velocity - truth);
  }
  r.drive_velocity_samples = static_cast<long>(e.size());
  if (e.size() < 10) return;
  auto& sigma = r.drive_velocity_sigma;
  sigma = noise_bound(e, 0, in.confidence).sigma;
  const double step = in.velocity_quantization_step;
  r.drive_velocity_quantization_dominated = step > 0.0 && sigma.estimate < step;
  if (r.drive_velocity_quantization_dominated) {
    sigma.bound = std::max(sigma.bound, 0.5 * step);
    notes.push_back(fmt("drive velocity: its error at standstill, %.3g, is below one 0x606C unit (%.3g): nothing is "
                        "seen of it at rest, so no velocity_noise_sigma is offered; take one from the drive's "
                        "datasheet",
                        sigma.estimate, step));
    return;
  }
  notes.push_back(fmt("drive velocity: RMS error %.3g at standstill (upper bound %.3g, bias included); in motion a "
                      "drive's velocity can be noisier, and its lag is not measured here: declare velocity_lag_ms "
                      "from its filter",
                      sigma.estimate, sigma.bound));
}

NoiseResult analyse_noise(const CalibrationFitInput& in, std::vector<std::string>& notes) {
  NoiseResult r;
  r.quantization_step = in.quantization_step;
  std::vector<double> t, q;
  for (const auto& s : in.samples) {
    if (s.segment < 0 && s.settled && !s.held) {
      t.push_back(s.time);
      q.push_back(s.position);
    }
  }
  r.samples = static_cast<long>(q.size());
  if (q.size() < 10) {
    analyse_drive_velocity(in, 0.0, r, notes);
    return r;
  }
  const NoiseAboutLine about = noise_about_line(t, q, in.confidence);
  const Line& line = about.line;
  const std::vector<double>& res = about.residuals;
  const auto n = static_cast<double>(q.size());
  r.lag1_correlation = about.noise.lag1_correlation;
  r.effective_samples = about.noise.effective_samples;
  const double s2 = line.residual_variance;
  r.sigma = about.noise.sigma;
  r.drift = line.slope;
  r.drift_standard_error = line.sxx > 0.0 ? std::sqrt(s2 / line.sxx * n / r.effective_samples) : 0.0;
  // The joint's true velocity at rest: its drift where that is significant, else 0 (an
  // insignificant slope is the encoder's noise, not motion).
  const bool drifting = r.drift_standard_error > 0.0 && std::abs(r.drift) > 3.0 * r.drift_standard_error;
  analyse_drive_velocity(in, drifting ? r.drift : 0.0, r, notes);
  const double step = in.quantization_step;
  if (step > 0.0 && r.sigma.estimate < step) {
    r.quantization_dominated = true;
    r.sigma.bound = std::max(r.sigma.bound, 0.5 * step);
    notes.push_back(fmt("noise: sigma %.3g is below one count (%.3g): quantization-dominated; the noise bound is "
                        "raised to half a count (%.3g), since noise that does not cross a count is not seen",
                        r.sigma.estimate, step, r.sigma.bound));
  }
  if (drifting) {
    notes.push_back(fmt("noise: the standstill drifted by %.3g per s (%.3g over the phase): a joint creeping under "
                        "a load, or a warming encoder; sigma is taken about the drift",
                        r.drift, r.drift * (t.back() - t.front())));
  }
  // Histogram over +-4 sigma.
  const double width = std::max(8.0 * r.sigma.estimate, step > 0.0 ? 4.0 * step : 1e-12) / 40.0;
  r.histogram_centre.resize(40);
  r.histogram_count.assign(40, 0);
  for (int b = 0; b < 40; ++b) r.histogram_centre[static_cast<std::size_t>(b)] = (b - 19.5) * width;
  for (const double x : res) {
    const int b = static_cast<int>(std::floor(x / width + 20.0));
    if (b >= 0 && b < 40) ++r.histogram_count[static_cast<std::size_t>(b)];
  }
  return r;
}

SegmentResult analyse_segment(int index, double velocity, const std::vector<const CalibrationSample*>& samples,
                              const CalibrationFitInput& in) {
  SegmentResult s;
  s.index = index;
  s.velocity = velocity;
  s.samples = static_cast<long>(samples.size());
  for (const auto* x : samples) s.max_force = std::max(s.max_force, std::abs(x->force));
  s.contact = s.max_force > in.contact_force;
  s.batches = std::min<int>(kMaxBatches, static_cast<int>(samples.size() / kMinBatchSamples));
  if (s.batches < kMinBatches) {
    s.too_short = true;
    s.batches = 0;
  }
  double sum = 0.0;
  for (const auto* x : samples) sum += x->torque;
  s.mean_torque = samples.empty() ? 0.0 : sum / static_cast<double>(samples.size());
  if (s.batches > 0) {
    // Batch means over the samples in time order (they may straddle passes: fine).
    std::vector<double> means(static_cast<std::size_t>(s.batches), 0.0);
    const std::size_t per = samples.size() / static_cast<std::size_t>(s.batches);
    for (int b = 0; b < s.batches; ++b) {
      double m = 0.0;
      for (std::size_t i = 0; i < per; ++i) m += samples[static_cast<std::size_t>(b) * per + i]->torque;
      means[static_cast<std::size_t>(b)] = m / static_cast<double>(per);
    }
    const double mb = std::accumulate(means.begin(), means.end(), 0.0) / s.batches;
    double v = 0.0;
    for (const double m : means) v += (m - mb) * (m - mb);
    s.standard_error = std::sqrt(v / (s.batches - 1.0) / s.batches);
  }
  // Measured velocity: pooled slope over the passes (a pass = a run without a gap in time).
  double sxy = 0.0, sxx = 0.0;
  std::size_t start = 0;
  for (std::size_t i = 1; i <= samples.size(); ++i) {
    if (i == samples.size() || samples[i]->time - samples[i - 1]->time > 1.5 * in.period_s) {
      // The real positions of the pass only (a held sample repeats the last one).
      double mt = 0.0, mq = 0.0;
      std::size_t real = 0;
      for (std::size_t k = start; k < i; ++k) {
        if (samples[k]->held) continue;
        mt += samples[k]->time;
        mq += samples[k]->position;
        ++real;
      }
      if (real > 2) {
        mt /= static_cast<double>(real);
        mq /= static_cast<double>(real);
        for (std::size_t k = start; k < i; ++k) {
          if (samples[k]->held) continue;
          sxx += (samples[k]->time - mt) * (samples[k]->time - mt);
          sxy += (samples[k]->time - mt) * (samples[k]->position - mq);
        }
      }
      start = i;
    }
  }
  s.measured_velocity = sxx > 0.0 ? sxy / sxx : 0.0;
  return s;
}

struct WlsResult {
  Eigen::Vector3d theta = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double chi2 = 0.0;
  int n = 0;
  bool ok = false;
};

// tau = I+ [v>0] - I- [v<0] + b v over the segments marked in_fit.
WlsResult wls(const std::vector<SegmentResult>& segs) {
  WlsResult r;
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d y = Eigen::Vector3d::Zero();
  int positive = 0, negative = 0;
  for (const auto& s : segs) {
    if (!s.in_fit) continue;
    const Eigen::Vector3d x(s.velocity > 0 ? 1.0 : 0.0, s.velocity < 0 ? -1.0 : 0.0, s.velocity);
    const double w = 1.0 / (s.standard_error * s.standard_error);
    a += w * x * x.transpose();
    y += w * x * s.mean_torque;
    (s.velocity > 0 ? positive : negative)++;
    ++r.n;
  }
  if (positive < 2 || negative < 2) return r;
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(a);
  if (!lu.isInvertible()) return r;
  r.cov = lu.inverse();
  r.theta = r.cov * y;
  for (const auto& s : segs) {
    if (!s.in_fit) continue;
    const double model = (s.velocity > 0 ? r.theta[0] : -r.theta[1]) + r.theta[2] * s.velocity;
    const double z = (s.mean_torque - model) / s.standard_error;
    r.chi2 += z * z;
  }
  r.ok = true;
  return r;
}

double model_torque(const Eigen::Vector3d& theta, double v) noexcept {
  return (v > 0 ? theta[0] : -theta[1]) + theta[2] * v;
}

constexpr int kLoadBins = 20;            // position bins per segment for the load fit
constexpr int kLoadMinBinSamples = 20;   // a bin with fewer is left out
constexpr int kLoadGrid = 101;           // points on the window where the band is evaluated
constexpr std::size_t kLoadEdgeBins = 5;  // the profile's outer bins that carry it to the window's ends

// One segment's samples in one position bin: the regressors' means.
struct LoadObservation {
  int bin = 0, level = 0;
  double sign = 0.0, velocity = 0.0, sin_q = 0.0, cos_q = 0.0, torque = 0.0;
};

// The load as the two directions' torques at the same positions read it (calibration_fit.hpp).
LoadFit fit_load(const CalibrationFitInput& in, const std::vector<SegmentResult>& segments,
                 std::map<int, std::vector<const CalibrationSample*>>& by_segment, std::vector<std::string>& notes) {
  LoadFit r;
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& s : segments) {
    if (!s.in_fit) continue;
    for (const auto* x : by_segment[s.index]) {
      if (x->held) continue;
      lo = std::min(lo, x->position);
      hi = std::max(hi, x->position);
    }
  }
  if (!(hi > lo)) return r;
  r.span = hi - lo;
  r.window_min = in.travel_max > in.travel_min ? std::min(in.travel_min, lo) : lo;
  r.window_max = in.travel_max > in.travel_min ? std::max(in.travel_max, hi) : hi;
  const double travel = in.travel_max > in.travel_min ? in.travel_max - in.travel_min : r.span;
  r.gravity = in.gravity && travel >= kCalibrationGravityMinTravel;
  if (in.gravity && !r.gravity) {
    notes.push_back(fmt("load: calibration.gravity asks for the gravity term, but the travel spans %.3g rad "
                        "(calibration.travel [%.3g, %.3g]); its fit needs at least %.3g rad: only the offset is "
                        "fitted, and the bound takes in what the sine does over the travel",
                        travel, in.travel_min, in.travel_max, kCalibrationGravityMinTravel));
  }
  std::vector<LoadObservation> obs;
  for (const auto& s : segments) {
    if (!s.in_fit) continue;
    std::array<LoadObservation, kLoadBins> sum{};
    std::array<int, kLoadBins> count{};
    for (const auto* x : by_segment[s.index]) {
      if (x->held) continue;
      const int bin = std::min(kLoadBins - 1, static_cast<int>((x->position - lo) / (hi - lo) * kLoadBins));
      auto& o = sum[static_cast<std::size_t>(bin)];
      o.sin_q += std::sin(x->position);
      o.cos_q += std::cos(x->position);
      o.torque += x->torque;
      ++count[static_cast<std::size_t>(bin)];
    }
    for (int bin = 0; bin < kLoadBins; ++bin) {
      const int n = count[static_cast<std::size_t>(bin)];
      if (n < kLoadMinBinSamples) continue;
      LoadObservation o = sum[static_cast<std::size_t>(bin)];
      o.bin = bin;
      o.level = s.index / 2;
      o.sign = s.velocity > 0 ? 1.0 : -1.0;
      o.velocity = s.velocity;
      o.sin_q /= n;
      o.cos_q /= n;
      o.torque /= n;
      obs.push_back(o);
    }
  }
  const int p = r.gravity ? 5 : 3;  // F, b, offset (, c1, c2)
  int forward = 0;
  for (const auto& o : obs) forward += o.sign > 0;
  if (static_cast<int>(obs.size()) < p + 3 || forward == 0 || forward == static_cast<int>(obs.size())) return r;
  const auto n = static_cast<Eigen::Index>(obs.size());
  Eigen::MatrixXd x(n, p);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& o = obs[static_cast<std::size_t>(i)];
    x(i, 0) = o.sign;
    x(i, 1) = o.velocity;
    x(i, 2) = -1.0;  // the actuator holds the load: its torque is minus the load's
    if (r.gravity) {
      x(i, 3) = -o.sin_q;
      x(i, 4) = -o.cos_q;
    }
    y(i) = o.torque;
  }
  const Eigen::MatrixXd a = x.transpose() * x;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(a);
  if (!lu.isInvertible()) return r;
  const Eigen::VectorXd theta = lu.solve(x.transpose() * y);
  const Eigen::VectorXd residual = y - x * theta;
  std::vector<double> res(residual.data(), residual.data() + residual.size());
  // Bins of one pass follow each other: their residuals correlate, which the lag-1 factor takes in.
  double ss = 0.0, lag = 0.0;
  for (std::size_t i = 0; i < res.size(); ++i) {
    ss += res[i] * res[i];
    if (i > 0) lag += res[i] * res[i - 1];
  }
  const double rho = std::clamp(ss > 0.0 ? lag / ss : 0.0, 0.0, 0.99);
  const double s2 = ss / static_cast<double>(n - p) * (1.0 + rho) / (1.0 - rho);
  const Eigen::MatrixXd cov = s2 * lu.inverse();
  r.fitted = true;
  r.observations = static_cast<int>(n);
  r.symmetric_coulomb = theta(0);
  r.offset = {.estimate = theta(2), .bound = 0.0, .standard_error = std::sqrt(cov(2, 2))};
  LoadModel& m = r.model;
  m.offset = theta(2);
  if (r.gravity) {
    const double c1 = theta(3), c2 = theta(4);
    const double amplitude = std::hypot(c1, c2);
    const Eigen::Vector2d da(c1 / amplitude, c2 / amplitude);
    const Eigen::Vector2d dp(-c2 / (amplitude * amplitude), c1 / (amplitude * amplitude));
    const Eigen::Matrix2d c = cov.block<2, 2>(3, 3);
    m.amplitude = amplitude;
    m.phase = std::atan2(c2, c1);  // A sin(q + phase) = A cos(phase) sin q + A sin(phase) cos q
    r.amplitude = {.estimate = amplitude, .bound = 0.0, .standard_error = std::sqrt(da.dot(c * da))};
    r.phase = {.estimate = m.phase, .bound = 0.0, .standard_error = std::sqrt(dp.dot(c * dp))};
  }
  // The band: |model - truth| <= k sqrt(g' C g) at every q at once (Scheffé, normal approximation).
  const int pl = r.gravity ? 3 : 1;
  const double k = std::sqrt(chi_square_quantile(in.confidence, pl));
  const Eigen::MatrixXd cl = cov.block(2, 2, pl, pl);
  for (int i = 0; i < kLoadGrid; ++i) {
    const double q = r.window_min + (r.window_max - r.window_min) * i / (kLoadGrid - 1.0);
    Eigen::VectorXd g(pl);
    g(0) = 1.0;
    if (r.gravity) {
      g(1) = std::sin(q);
      g(2) = std::cos(q);
    }
    r.band = std::max(r.band, k * std::sqrt(g.dot(cl * g)));
  }
  // The profile: per position bin, the mean over the levels that crossed it both ways of their two
  // directions' mean residuals. Friction, odd in the direction, cancels from it; what is left is
  // the load's error there. Out to the window's ends it goes on along the line through the outer
  // bins of that side (the positions nearest the reversal points are not settled).
  constexpr int levels = CalibrationSettings::kMaxLevels;
  std::array<std::array<std::array<double, 2>, levels>, kLoadBins> sum{};
  std::array<std::array<std::array<int, 2>, levels>, kLoadBins> count{};
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto b = static_cast<std::size_t>(obs[i].bin);
    const auto l = static_cast<std::size_t>(std::clamp(obs[i].level, 0, levels - 1));
    const std::size_t d = obs[i].sign > 0 ? 0 : 1;
    sum[b][l][d] += res[i];
    ++count[b][l][d];
  }
  std::vector<double> where, profile;
  for (std::size_t b = 0; b < kLoadBins; ++b) {
    double total = 0.0;
    int crossed = 0;
    for (std::size_t l = 0; l < levels; ++l) {
      if (count[b][l][0] == 0 || count[b][l][1] == 0) continue;
      total += 0.5 * (sum[b][l][0] / count[b][l][0] + sum[b][l][1] / count[b][l][1]);
      ++crossed;
    }
    if (crossed == 0) continue;
    where.push_back(lo + (static_cast<double>(b) + 0.5) * (hi - lo) / kLoadBins);
    profile.push_back(total / crossed);
    r.spread = std::max(r.spread, std::abs(profile.back()));
  }
  const std::size_t edge = std::min<std::size_t>(kLoadEdgeBins, profile.size());
  if (edge >= 2) {
    const Line left = fit_line(std::span(where).first(edge), std::span(profile).first(edge));
    const Line right = fit_line(std::span(where).last(edge), std::span(profile).last(edge));
    r.spread = std::max(r.spread, std::abs(profile.front()) + std::abs(left.slope) * std::max(0.0, where.front() - r.window_min));
    r.spread = std::max(r.spread, std::abs(profile.back()) + std::abs(right.slope) * std::max(0.0, r.window_max - where.back()));
  }
  m.error_bound = r.band + r.spread;
  r.written = r.gravity || std::abs(r.offset.estimate) > kSignificant * r.offset.standard_error;
  if (!r.written) {
    notes.push_back(fmt("load: offset %.3g +- %.2g, within 2 standard errors of none: no load model offered",
                        r.offset.estimate, r.offset.standard_error));
    return r;
  }
  notes.push_back(fmt("load: offset %.4g +- %.2g along +q, the mean of the two directions' torques (friction "
                      "read as symmetric, %.4g)",
                      r.offset.estimate, r.offset.standard_error, r.symmetric_coulomb));
  if (r.gravity) {
    notes.push_back(fmt("load: gravity amplitude %.4g +- %.2g, phase %.4g +- %.2g rad", r.amplitude.estimate,
                        r.amplitude.standard_error, r.phase.estimate, r.phase.standard_error));
  }
  notes.push_back(fmt("load: error_bound %.3g: the fit's 95 %% band %.3g + the load profile's largest residual "
                      "%.3g",
                      m.error_bound, r.band, r.spread) +
                  fmt(", on the calibration's window %.3g to %.3g (beyond it the model is not measured)",
                      r.window_min, r.window_max));
  return r;
}

}  // namespace

double normal_quantile(double p) noexcept {
  // Acklam's rational approximation (relative error < 1.2e-9).
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                                 1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                                 6.680131188771972e+01, -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                                 -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                                 3.754408661907416e+00};
  if (!(p > 0.0 && p < 1.0)) return p <= 0.0 ? -INFINITY : INFINITY;
  const double low = 0.02425;
  if (p < low) {
    const double q = std::sqrt(-2.0 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  if (p > 1.0 - low) return -normal_quantile(1.0 - p);
  const double q = p - 0.5;
  const double r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
}

double student_t_quantile(double p, double dof) noexcept {
  if (dof <= 1.0) return std::tan(std::numbers::pi * (p - 0.5));
  if (dof <= 2.0) return (2.0 * p - 1.0) / std::sqrt(2.0 * p * (1.0 - p));
  // Cornish–Fisher expansion about the normal quantile (Abramowitz & Stegun 26.7.5).
  const double z = normal_quantile(p);
  const double z2 = z * z;
  const double g1 = (z2 + 1.0) * z / 4.0;
  const double g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
  const double g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
  const double g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
  return z + g1 / dof + g2 / (dof * dof) + g3 / (dof * dof * dof) + g4 / (dof * dof * dof * dof);
}

double chi_square_quantile(double p, double dof) noexcept {
  const double z = normal_quantile(p);
  const double h = 2.0 / (9.0 * dof);
  const double c = 1.0 - h + z * std::sqrt(h);
  return dof * c * c * c;
}

CalibrationFitInput fit_input(const CalibrationController& calibration, double period_s,
                              double quantization_step, double velocity_quantization_step) noexcept {
  return CalibrationFitInput{
      .samples = calibration.record(),
      .plan = std::span(calibration.plan()).first(static_cast<std::size_t>(calibration.segment_count())),
      .period_s = period_s,
      .quantization_step = quantization_step,
      .velocity_quantization_step = velocity_quantization_step,
      .contact_force = calibration.settings().contact_force,
      .gravity = calibration.settings().gravity,
      .travel_min = calibration.settings().travel_min,
      .travel_max = calibration.settings().travel_max};
}

CalibrationResult analyse_calibration(const CalibrationFitInput& in) {
  CalibrationResult out;
  out.noise = analyse_noise(in, out.notes);

  // Segments.
  std::map<int, std::vector<const CalibrationSample*>> by_segment;
  for (const auto& s : in.samples) {
    if (s.segment >= 0 && s.settled) by_segment[s.segment].push_back(&s);
  }
  for (const auto& [index, samples] : by_segment) {
    if (index >= static_cast<int>(in.plan.size())) continue;
    out.segments.push_back(analyse_segment(index, in.plan[static_cast<std::size_t>(index)].velocity, samples, in));
  }
  for (auto& s : out.segments) {
    s.in_fit = !s.contact && !s.too_short && s.standard_error > 0.0;
    if (s.contact) {
      out.notes.push_back(fmt("segment %.0f (%.3g per s): excluded, the force sensor read contact (%.3g > %.3g)",
                              s.index + 1.0, s.velocity, s.max_force, in.contact_force));
    } else if (s.too_short) {
      out.notes.push_back(fmt("segment %.0f (%.3g per s): excluded, too few settled samples (%.0f)", s.index + 1.0,
                              s.velocity, static_cast<double>(s.samples)));
    }
  }

  // Fit; peel off the Stribeck region from the slow end of each direction while it lies above.
  WlsResult fit = wls(out.segments);
  for (bool changed = fit.ok; changed;) {
    changed = false;
    for (const int dir : {1, -1}) {
      SegmentResult* slowest = nullptr;
      int count = 0;
      for (auto& s : out.segments) {
        if (!s.in_fit || (s.velocity > 0) != (dir > 0)) continue;
        ++count;
        if (slowest == nullptr || std::abs(s.velocity) < std::abs(slowest->velocity)) slowest = &s;
      }
      if (slowest == nullptr || count <= 2) continue;
      // The friction magnitude above the fit, in its own standard errors.
      const double above = dir * (slowest->mean_torque - model_torque(fit.theta, slowest->velocity));
      if (above > kSignificant * slowest->standard_error) {
        slowest->in_fit = false;
        slowest->stribeck = true;
        changed = true;
      }
    }
    if (changed) fit = wls(out.segments);
  }
  if (!fit.ok) {
    out.failure = "too few usable segments: the fit needs two velocity levels in each direction without contact";
    return out;
  }

  const int p = 3;
  out.fit.dof = std::max(1, std::min(fit.n - p, kMaxBatches - 1));
  out.fit.birge_ratio = fit.n > p ? std::sqrt(fit.chi2 / (fit.n - p)) : 1.0;
  const double scale = std::max(1.0, out.fit.birge_ratio);
  const double t = student_t_quantile(in.confidence, out.fit.dof);
  auto bounded = [&](int i) {
    Estimate e;
    e.estimate = fit.theta[i];
    e.standard_error = scale * std::sqrt(fit.cov(i, i));
    e.bound = e.estimate - t * e.standard_error;
    return e;
  };
  out.fit.coulomb_positive = bounded(0);
  out.fit.coulomb_negative = bounded(1);
  out.fit.viscous = bounded(2);

  for (auto& s : out.segments) s.residual = s.mean_torque - model_torque(fit.theta, s.velocity);
  for (const auto& s : out.segments) {
    if (!s.stribeck) continue;
    const double friction = std::abs(s.mean_torque - fit.theta[2] * s.velocity);
    double& breakaway = s.velocity > 0 ? out.fit.breakaway_positive : out.fit.breakaway_negative;
    breakaway = std::max(breakaway, friction);
    out.fit.stribeck_below = std::max(out.fit.stribeck_below, std::abs(s.velocity));
  }
  if (out.fit.stribeck_below > 0.0) {
    out.notes.push_back(fmt("friction: Stribeck region below %.3g per s: the slow segments lie above the fit; "
                            "breakaway at least %.4g (+) / %.4g (-); the written Coulomb value is the sliding "
                            "friction's bound, which is below it",
                            out.fit.stribeck_below, out.fit.breakaway_positive, out.fit.breakaway_negative));
  }

  // Ripple: the friction magnitude's residual (torque less its segment's mean, signed by the
  // direction) binned by position, once from the forward segments and once from the backward
  // ones. Friction that varies with position shows in both at the same places; noise, and the
  // loop's transients near the reversal points, do not: the ripple is the covariance of the two
  // profiles (independent noise averages out of it), significant when their correlation is (1 %).
  // Only the slower half of the levels: the loop follows the ripple there.
  std::vector<double> speeds;
  for (const auto& s : out.segments) {
    if (s.in_fit) speeds.push_back(std::abs(s.velocity));
  }
  std::sort(speeds.begin(), speeds.end());
  const double ripple_speed = speeds.empty() ? 0.0 : speeds[(speeds.size() - 1) / 2];
  {
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& s : out.segments) {
      if (!s.in_fit || std::abs(s.velocity) > ripple_speed) continue;
      for (const auto* x : by_segment[s.index]) {
        if (x->held) continue;
        lo = std::min(lo, x->position);
        hi = std::max(hi, x->position);
      }
    }
    if (hi > lo) {
      std::array<std::vector<double>, 2> sum{std::vector<double>(kRippleBins, 0.0), std::vector<double>(kRippleBins, 0.0)};
      std::array<std::vector<long>, 2> count{std::vector<long>(kRippleBins, 0), std::vector<long>(kRippleBins, 0)};
      for (const auto& s : out.segments) {
        if (!s.in_fit || std::abs(s.velocity) > ripple_speed) continue;
        const std::size_t side = s.velocity > 0 ? 0 : 1;
        const double direction = s.velocity > 0 ? 1.0 : -1.0;
        for (const auto* x : by_segment[s.index]) {
          if (x->held) continue;  // its position is not where its torque acted
          const int bin = std::min(kRippleBins - 1, static_cast<int>((x->position - lo) / (hi - lo) * kRippleBins));
          sum[side][static_cast<std::size_t>(bin)] += direction * (x->torque - s.mean_torque);
          ++count[side][static_cast<std::size_t>(bin)];
        }
      }
      std::vector<double> forward, backward;
      for (int bin = 0; bin < kRippleBins; ++bin) {
        const auto k = static_cast<std::size_t>(bin);
        if (count[0][k] < 20 || count[1][k] < 20) continue;
        const double f = sum[0][k] / static_cast<double>(count[0][k]);
        const double r = sum[1][k] / static_cast<double>(count[1][k]);
        forward.push_back(f);
        backward.push_back(r);
        out.ripple.position.push_back(lo + (bin + 0.5) * (hi - lo) / kRippleBins);
        out.ripple.residual.push_back(0.5 * (f + r));
      }
      const auto n = static_cast<double>(forward.size());
      if (forward.size() > 5) {
        const double mf = std::accumulate(forward.begin(), forward.end(), 0.0) / n;
        const double mr = std::accumulate(backward.begin(), backward.end(), 0.0) / n;
        double cov = 0.0, vf = 0.0, vr = 0.0;
        for (std::size_t i = 0; i < forward.size(); ++i) {
          cov += (forward[i] - mf) * (backward[i] - mr);
          vf += (forward[i] - mf) * (forward[i] - mf);
          vr += (backward[i] - mr) * (backward[i] - mr);
        }
        const double r = vf > 0.0 && vr > 0.0 ? cov / std::sqrt(vf * vr) : 0.0;
        const double t_stat = r * std::sqrt((n - 2.0) / std::max(1e-12, 1.0 - r * r));
        out.ripple.significant = t_stat > student_t_quantile(0.99, n - 2.0);
        out.ripple.amplitude = std::sqrt(2.0 * std::max(0.0, cov / n));
        // How far the friction dips below its mean somewhere on the travel (the profile's lowest
        // bin): what the written value must give up. The loop attenuates a fast ripple and the
        // bins average it, so the dip is taken as measured, noise included (which only deepens it).
        const double mean = std::accumulate(out.ripple.residual.begin(), out.ripple.residual.end(), 0.0) / n;
        out.ripple.depth = std::max(0.0, mean - *std::min_element(out.ripple.residual.begin(), out.ripple.residual.end()));
      }
    }
  }

  out.load = fit_load(in, out.segments, by_segment, out.notes);

  // What is written.
  WrittenFriction& w = out.written;
  w.coulomb = std::min(out.fit.coulomb_positive.bound, out.fit.coulomb_negative.bound);
  w.coulomb_negative = out.fit.coulomb_negative.bound;
  if (out.load.written) {
    // With the offset read as a load, I- alone would be friction plus that load: the negative side
    // takes the symmetric friction's bound where it is lower, a lower bound under either reading.
    const double mean = 0.5 * (fit.theta[0] + fit.theta[1]);
    const double mean_se = 0.5 * scale * std::sqrt(fit.cov(0, 0) + fit.cov(1, 1) + 2.0 * fit.cov(0, 1));
    w.coulomb_negative = std::min(w.coulomb_negative, mean - t * mean_se);
  }
  // Over the whole velocity range: a segment whose friction is significantly below the line lowers it.
  for (const auto& s : out.segments) {
    if (!s.in_fit) continue;
    const double friction = std::abs(s.mean_torque - fit.theta[2] * s.velocity);
    const double intercept = s.velocity > 0 ? fit.theta[0] : fit.theta[1];
    if (friction < intercept - kSignificant * s.standard_error * scale) {
      const double bound = friction - t * s.standard_error * scale;
      w.coulomb = std::min(w.coulomb, bound);
      if (s.velocity < 0) w.coulomb_negative = std::min(w.coulomb_negative, bound);
      out.notes.push_back(fmt("friction: at %.3g per s the friction (%.4g) is below the fit's intercept (%.4g); the "
                              "written Coulomb value is lowered to %.4g",
                              s.velocity, friction, intercept, bound));
    }
  }
  if (out.ripple.significant) {
    w.coulomb -= out.ripple.depth;
    w.coulomb_negative -= out.ripple.depth;
    out.notes.push_back(fmt("friction: ripple with position, amplitude %.3g, deepest dip %.3g below the mean: the "
                            "written Coulomb values are lowered by the dip (the lowest over the travel)",
                            out.ripple.amplitude, out.ripple.depth));
  }
  w.coulomb = std::max(0.0, w.coulomb);
  w.coulomb_negative = std::max(0.0, w.coulomb_negative);
  w.viscous = std::max(0.0, out.fit.viscous.bound);
  w.noise_sigma = out.noise.sigma.bound;
  w.quantization_step = in.quantization_step;

  // The ambiguity that torque alone cannot resolve.
  const double difference = fit.theta[1] - fit.theta[0];
  const double se = scale * std::sqrt(fit.cov(0, 0) + fit.cov(1, 1) - 2.0 * fit.cov(0, 1));
  out.fit.asymmetric = std::abs(difference) > kSignificant * se;
  if (out.fit.asymmetric) {
    // Five figures: two fmt calls (it takes four).
    out.notes.push_back(fmt("ambiguity: I+ = %.4g and I- = %.4g differ by %.3g (> 2 standard errors): asymmetric "
                            "Coulomb friction, or a constant offset force (gravity, a spring) of %.3g along + ",
                            fit.theta[0], fit.theta[1], std::abs(difference), 0.5 * difference) +
                        fmt("with symmetric friction %.4g; torque alone cannot tell them apart",
                            0.5 * (fit.theta[0] + fit.theta[1])));
    out.notes.push_back("ambiguity: over closed motion the per-direction intercepts are exact; the written coulomb, "
                        "min(I+, I-) at its lower bound, is safe under either reading");
  } else {
    out.notes.push_back("ambiguity: a constant offset force would shift I+ and I- apart alike; none is seen here "
                        "within 2 standard errors");
  }
  out.ok = true;
  return out;
}

}  // namespace teleop::control
