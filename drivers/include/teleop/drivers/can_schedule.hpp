#pragma once
// Worst-case response times of a set of CAN frames under non-preemptive fixed-priority arbitration
// (the lower identifier wins), for the configuration check that refuses a schedule which cannot
// make its deadlines (docs/design.md "CAN schedule"). Pure functions of the frame set: no clock,
// no bus. Start-up only (allocates).
//
// The analysis is Davis, Burns, Bril and Lukkien 2007 ("Controller Area Network (CAN)
// schedulability analysis: Refuted, revisited and revised", Real-Time Systems 35): blocking by one
// lower-priority frame already on the wire, interference of higher-priority frames (with the
// one-bit arbitration window), and every instance of the frame within its level-m busy period
// (the "multiple instances" fix). Every frame is released once per common period, at a known
// offset with release jitter: frame k is queued somewhere in [offset_k, offset_k + jitter_k] of
// each period. The offsets sharpen the original's critical instant, soundly:
//   - a higher-priority frame k interferes with frame m only through its instances released
//     before m can start (offset_k + nT < latest release of m + w + one bit) and not certainly
//     finished before m is first queued (latest end of k + nT > offset_m);
//   - a lower-priority frame j blocks m only if one of its instances can start before m's latest
//     release and end after m's earliest.
// Both use the other frames' latest ends, so the analysis is iterated from the smallest ends the
// frames could have upwards until nothing changes (the least fixed point, as in holistic
// analysis). Sound by induction on finishing times: every instance the bound of a frame relies on
// (a lower one on the wire when it is queued, a higher one ahead of it, its own previous one)
// finishes before it does, so the first instance to overrun its bound cannot exist.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace teleop::drivers {

struct ScheduledFrame {
  std::uint32_t id = 0;       // 11- or 29-bit identifier: arbitration order
  bool extended = false;      // 29-bit; loses to a standard frame of the same base id
  std::uint32_t bits = 0;     // length on the wire, worst-case stuffing (worst_case_frame_bits)
  std::int64_t offset_ns = 0; // earliest release in each period, from the set's time origin
  std::int64_t jitter_ns = 0; // latest release = offset + jitter
  std::string label;          // names the frame in messages ("node 3 TPDO1")
};

struct ScheduleInput {
  std::vector<ScheduledFrame> frames;
  std::int64_t period_ns = 1'000'000;  // each frame is released once per period
  std::uint32_t bitrate = 1'000'000;   // bit/s
};

inline constexpr std::int64_t kNoBound = std::numeric_limits<std::int64_t>::max();

struct FrameResponse {
  // The latest end of the frame's transmission, from the time origin of the period it was
  // released in; kNoBound when the level-m busy period does not end (the frames of this priority
  // and above load the bus by 100 % or more).
  std::int64_t latest_end_ns = kNoBound;
  std::int64_t transmission_ns = 0;  // its own time on the wire (C_m)
  std::int64_t blocking_ns = 0;      // B_m: the longest lower-priority frame that can block it
  std::int64_t interference_ns = 0;  // higher-priority frames (and its own earlier instances) ahead of the worst instance
  int instances = 0;                 // Q_m: instances in the busy period that were checked
  [[nodiscard]] bool bounded() const noexcept { return latest_end_ns != kNoBound; }
};

// One response per input frame, in input order. Throws a parameter Error for a set that describes
// no bus (bitrate 0, period not positive, negative offset or jitter, a frame of 0 bits, two frames
// with the same identifier: arbitration would not settle).
[[nodiscard]] std::vector<FrameResponse> analyse_can_schedule(const ScheduleInput& input);

// The time one bit takes at `bitrate`, rounded up to whole ns (exact for the CiA bit rates).
[[nodiscard]] std::int64_t bit_time_ns(std::uint32_t bitrate) noexcept;

}  // namespace teleop::drivers
