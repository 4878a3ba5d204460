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
//   windowed  displacements over a sliding window of W samples. The triangle inequality
//             (Coulomb) and Cauchy–Schwarz (viscous) bound the window's dissipation from below,
//             while the noise in a window's displacement is that of one sample, so the noise
//             terms to subtract shrink by W per unit time. Each sample contributes 1/W of the
//             window ending there (the mean of W interleaved non-overlapping window series, each
//             a lower bound). The noise terms carry a safety margin (1 + noise_margin).
//   multiwindow (default) the same bound over several windows at once (`windows`, e.g. 50, 200,
//             1000, 5000 samples), each kept as R <= kMaxBlocks block means of s = W/R samples:
//             the displacement of a window is the difference of two block means R blocks apart,
//             which is still a lower bound (it averages s sliding windows) and carries 1/s of the
//             noise variance. Memory per joint is O(number of windows), not O(W). Each window has
//             a failure probability (its noise gaining more than its share of `tolerance` over
//             any stretch within an hour, a tail bound, docs/design.md "Several windows"); the
//             windows whose probabilities fit 1 - `confidence` in the configured order are
//             admitted, and each component credits the largest admitted window's bound.
// All apply the cumulative lower bound of eq. 22, per friction component.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace teleop::control {

enum class EstimatorKind : std::uint8_t { none, paper, exact, windowed, multiwindow };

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
  // b_c for motion in the negative direction; unset = coulomb. A window's displacement d > 0 has
  // moved forward at least d (whatever it did in between), so b_c+ |d| is still a lower bound on
  // its Coulomb dissipation, and b_c- |d| for d < 0: the sign of d picks the coefficient.
  std::optional<double> coulomb_negative = std::nullopt;

  // The Coulomb coefficient for a displacement of this sign.
  [[nodiscard]] double coulomb_for(double displacement) const noexcept {
    return displacement < 0.0 && coulomb_negative ? *coulomb_negative : coulomb;
  }
  [[nodiscard]] double coulomb_max() const noexcept {
    return coulomb_negative && *coulomb_negative > coulomb ? *coulomb_negative : coulomb;
  }
  void validate(const std::string& where) const;
  bool operator==(const FrictionModel&) const = default;
};

struct EstimatorSettings {
  static constexpr int kMaxWindow = 1024;         // windowed: W
  static constexpr int kMaxWindows = 8;           // multiwindow: how many windows
  static constexpr int kMaxLongWindow = 600'000;  // multiwindow: the longest W, samples
  static constexpr int kMaxBlocks = 16;           // multiwindow: block means kept per window
  EstimatorKind kind = EstimatorKind::multiwindow;
  int window = 50;            // W, samples (windowed; also the energy balance bound's smoothing)
  double noise_margin = 1.0;  // noise terms scaled by (1 + noise_margin) (windowed, multiwindow)
  // multiwindow: window lengths in samples, strictly increasing; the first `window_count` used.
  std::array<int, kMaxWindows> windows{50, 200, 1000, 5000};
  int window_count = 4;
  // multiwindow: probability, per hour of running and per joint, that the credited friction
  // energy never exceeds what friction dissipated by more than `tolerance` (J).
  double confidence = 0.999;
  double tolerance = 5e-4;

  void validate(const std::string& where) const;
  // All of it: none of the estimator's settings can change while running (check_retune).
  bool operator==(const EstimatorSettings&) const = default;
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

  // Cumulative noise-compensated estimate (eq. 22: each component's running sum, floored at 0);
  // multiwindow: per component the largest of the admitted windows'.
  [[nodiscard]] const FrictionEnergy& compensated() const noexcept { return compensated_; }
  // What has been reclaimed: each component's running maximum of compensated().
  [[nodiscard]] const FrictionEnergy& credited() const noexcept { return credited_; }
  // Cumulative eq. 7 and 9 on the same displacements without any compensation (for Fig. 4;
  // multiwindow: those of the first window).
  [[nodiscard]] const FrictionEnergy& uncompensated() const noexcept { return uncompensated_; }

  // The windows as used (one for none, paper, exact and windowed).
  struct WindowInfo {
    int length = 0;              // W, samples
    int block = 0;               // s, samples averaged per block mean
    double failure_probability = 0.0;  // per hour, both components; 0 where not computed
    bool admitted = false;       // credited (multiwindow: within the confidence target)
    FrictionEnergy compensated;  // this window's eq. 22 sums
  };
  [[nodiscard]] int window_count() const noexcept { return window_count_; }
  [[nodiscard]] WindowInfo window(int i) const noexcept;

  [[nodiscard]] const FrictionModel& model() const noexcept { return model_; }
  [[nodiscard]] const EstimatorSettings& settings() const noexcept { return settings_; }
  // Replaces the friction model between samples (SIGHUP reload); keeps the running sums.
  void set_model(const FrictionModel& model, const std::string& where = "friction estimator");
  // The same for a model already validated (real-time: no checks, no allocation). Recomputes the
  // noise terms and which windows are admitted.
  void set_model_unchecked(const FrictionModel& model) noexcept;
  void reset() noexcept;
  // A new start after a stop: forgets the past positions, keeps the running sums.
  void restart() noexcept;

 private:
  // One window: R block means of s samples in a ring of R + 1 (s = 1: a plain sliding window).
  struct Window {
    int length = 1, block = 1, blocks = 1;
    int offset = 0;                  // its ring's start in the pool
    double inv_block = 1.0, weight = 1.0;  // 1/s, 1/R
    double coulomb_noise = 0.0;      // subtracted from |displacement|
    double viscous_noise = 0.0;      // subtracted from displacement^2
    double failure_probability = 0.0;
    bool admitted = true;
    double position_sum = 0.0, stamp_sum = 0.0;  // of the block being filled
    int filled = 0;                  // samples in that block
    int stored = 0, head = 0;        // block means in the ring, next slot
    FrictionEnergy compensated;
  };
  static constexpr int kPool = EstimatorSettings::kMaxWindow + 1;
  static_assert(EstimatorSettings::kMaxWindows * (EstimatorSettings::kMaxBlocks + 1) <= kPool);

  // One displacement of window w spanning `span_periods` control periods.
  void account(Window& w, bool first, double displacement, double span_periods) noexcept;

  FrictionModel model_;
  EstimatorSettings settings_;
  double period_s_;
  bool quantization_clamped_ = true;

  std::array<Window, EstimatorSettings::kMaxWindows> windows_{};
  int window_count_ = 1;
  std::array<double, kPool> ring_position_{};  // block means of positions, per window's slice
  std::array<double, kPool> ring_stamp_{};     // and of their period counts
  std::int64_t periods_ = 0;
  bool started_ = false;

  FrictionEnergy compensated_;
  FrictionEnergy credited_;
  FrictionEnergy uncompensated_;
};

}  // namespace teleop::control
