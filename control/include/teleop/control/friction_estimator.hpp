#pragma once
// Conservative estimate of the energy that friction dissipates in one slave joint (paper §III–IV),
// computed a posteriori from measured positions, to be reclaimed into the energy tank.
//
// Estimators (EstimatorKind):
//   none      reclaims nothing.
//   paper     eq. 7, 9, 12, 18–22 as printed: noise constant sigma*sqrt(2/pi) and eq. 12 unclamped.
//             Kept for reproducing the paper; not conservative at slow motion.
//   exact     per sample with the correct statistics: E|eta(k)-eta(k-1)| = 2 sigma/sqrt(pi),
//             E[(eta(k)-eta(k-1))^2] = 2 sigma^2, eq. 12 clamped at zero.
//   windowed  (default) displacements over a sliding window of W samples. The triangle inequality
//             (Coulomb) and Cauchy–Schwarz (viscous) bound the window's dissipation from below,
//             while the noise in a window's displacement is that of one sample, so the noise
//             terms to subtract shrink by W per unit time. Each sample contributes 1/W of the
//             window ending there (the mean of W interleaved non-overlapping window series, each
//             a lower bound). The noise terms carry a safety margin (1 + noise_margin).
// All apply the cumulative lower bound of eq. 22, per friction component.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace teleop::control {

enum class EstimatorKind : std::uint8_t { none, paper, exact, windowed };

[[nodiscard]] std::string_view to_string(EstimatorKind kind) noexcept;
// Throws ParameterError naming the accepted names.
[[nodiscard]] EstimatorKind estimator_kind_from_string(std::string_view name);

// Friction and measurement model of one joint. SI units: the joint's position unit is m (or rad),
// so coulomb is N (N·m), viscous N·s/m (N·m·s/rad).
struct FrictionModel {
  double coulomb = 0.0;            // b_c
  double viscous = 0.0;            // b_v
  double quantization_step = 0.0;  // Delta_SZ, encoder resolution
  double noise_sigma = 0.0;        // sigma of the additive white Gaussian position noise

  void validate(const std::string& where) const;
};

struct EstimatorSettings {
  static constexpr int kMaxWindow = 1024;
  EstimatorKind kind = EstimatorKind::windowed;
  int window = 50;            // W, samples (windowed only)
  double noise_margin = 1.0;  // noise terms scaled by (1 + noise_margin) (windowed only)

  void validate(const std::string& where) const;
};

// Cumulative energies of one estimator since start, each >= 0 (eq. 22).
struct FrictionEnergy {
  double coulomb = 0.0;
  double viscous = 0.0;
  [[nodiscard]] double total() const noexcept { return coulomb + viscous; }
};

class FrictionEnergyEstimator {
 public:
  // Throws ParameterError (naming `where`, e.g. "slave joint 0") for a bad model or settings.
  FrictionEnergyEstimator(const FrictionModel& model, const EstimatorSettings& settings,
                          double period_s, const std::string& where = "friction estimator");

  // Real-time. Takes the position measured at this sample and returns the energy to move into the
  // tank now, >= 0: the rise of credited(), the running maximum of the cumulative compensated
  // estimate. The estimate is a lower bound on what friction has dissipated at every sample, and
  // dissipation only grows, so its running maximum is one too; the estimate itself falls at
  // standstill (the noise terms, with their margin, exceed what noise measures), and debiting
  // that fall drained the tank of a joint at rest below zero. The first call only sets the
  // reference; returns 0.
  // `periods` is how many control periods passed since the previous sample (more than 1 after
  // an overrun): the viscous bound divides by the real time a displacement took.
  [[nodiscard]] double update(double measured_position, int periods = 1) noexcept;

  // Cumulative noise-compensated estimate (eq. 22: each component's running sum, floored at 0).
  [[nodiscard]] const FrictionEnergy& compensated() const noexcept { return compensated_; }
  // What has been reclaimed: each component's running maximum of compensated().
  [[nodiscard]] const FrictionEnergy& credited() const noexcept { return credited_; }
  // Cumulative eq. 7 and 9 on the same displacements without any compensation (for Fig. 4).
  [[nodiscard]] const FrictionEnergy& uncompensated() const noexcept { return uncompensated_; }

  [[nodiscard]] const FrictionModel& model() const noexcept { return model_; }
  [[nodiscard]] const EstimatorSettings& settings() const noexcept { return settings_; }
  // Replaces the friction model between samples (SIGHUP reload); keeps the running sums.
  void set_model(const FrictionModel& model, const std::string& where = "friction estimator");
  // The same for a model already validated (real-time: no checks, no allocation).
  void set_model_unchecked(const FrictionModel& model) noexcept;
  void reset() noexcept;
  // A new start after a stop: forgets the past positions, keeps the running sums.
  void restart() noexcept {
    samples_seen_ = 0;
    head_ = 0;
    periods_ = 0;
  }

 private:
  // One displacement spanning `periods` control periods, contributing `weight` of its energy.
  void account(double displacement, std::int64_t periods, double weight) noexcept;

  FrictionModel model_;
  EstimatorSettings settings_;
  double period_s_;
  // Noise terms precomputed from the model and settings (set_model recomputes them).
  double coulomb_noise_ = 0.0;  // subtracted from |displacement|
  double viscous_noise_ = 0.0;  // subtracted from displacement^2
  bool quantization_clamped_ = true;

  std::array<double, EstimatorSettings::kMaxWindow + 1> history_{};       // ring of past positions
  std::array<std::int64_t, EstimatorSettings::kMaxWindow + 1> stamps_{};  // and their period counts
  std::int64_t periods_ = 0;
  int samples_seen_ = 0;
  int head_ = 0;

  FrictionEnergy compensated_;
  FrictionEnergy credited_;
  FrictionEnergy uncompensated_;
};

}  // namespace teleop::control
