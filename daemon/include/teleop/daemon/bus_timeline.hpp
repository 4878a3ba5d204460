#pragma once
// The cycle's timeline on one bus, measured from the frames' own timestamps (docs/design.md "The
// timed bus"): SYNC → last feedback, feedback → RPDOs on the wire, RPDO end → next SYNC (the
// margin) and the RPDOs that missed their SYNC. On SocketCAN the stamps are the kernel's (the
// receive timestamps and the transmit echo of our own frames); on the timed MemoryBus its clock.
//
// Real-time: histograms of fixed bins, allocated at construction; add() and the queries allocate
// nothing.
#include <cstdint>
#include <vector>

namespace teleop::daemon {

// Microsecond bins over [min_us, max_us]; values outside go to the end bins (and max/min keep
// the true extremes).
class MicrosecondHistogram {
 public:
  MicrosecondHistogram(int min_us, int max_us);
  void add(std::int64_t ns) noexcept;
  [[nodiscard]] std::uint64_t samples() const noexcept { return samples_; }
  // The q-quantile (0..1) in µs, to the bin; NaN without samples.
  [[nodiscard]] double quantile_us(double q) const noexcept;
  [[nodiscard]] double max_us() const noexcept;
  [[nodiscard]] double min_us() const noexcept;

 private:
  int min_us_;
  std::vector<std::uint64_t> bins_;
  std::uint64_t samples_ = 0;
  std::int64_t min_ns_ = INT64_MAX, max_ns_ = INT64_MIN;
};

struct BusTimeline {
  BusTimeline() : sync_to_feedback(0, 5'000), feedback_to_rpdo(0, 5'000), rpdo_margin(-5'000, 5'000) {}
  MicrosecondHistogram sync_to_feedback;
  MicrosecondHistogram feedback_to_rpdo;
  MicrosecondHistogram rpdo_margin;  // negative: the RPDO ended after the SYNC it was meant for
  std::uint64_t late_rpdos = 0;      // RPDOs whose echo came after the next SYNC's
};

}  // namespace teleop::daemon
