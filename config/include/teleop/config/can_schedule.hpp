#pragma once
// The cyclic CAN schedule of a configuration, analysed before any bus is touched
// (docs/design.md "CAN schedule"): per bus, the worst-case end of every cyclic frame after the
// SYNC (drivers' analyse_can_schedule), the feedback deadline that follows from it, and what the
// check refuses. Start-up only.
//
// The cycle as analysed, times from teleopd's write of the SYNC (the wake-up, where the feedback
// deadline is counted from):
//   SYNC on the wire after at most the adapter latency, then the drives' and the sensor's TPDOs,
//   each queued its response time after the SYNC's end (the declared [best, worst] is the release
//   jitter); feedback complete = the latest end of a TPDO teleopd waits for + the adapter latency;
//   the RPDOs are queued at the feedback deadline + the compute budget (+ the adapter latency),
//   the latest they can be: a cycle with a frame missing waits for the deadline; every frame must
//   be off the wire before the next SYNC. Only the cyclic frames are in it (heartbeats, EMCY and
//   SDO are not; docs/design.md says what they would add).
#include <cstdint>
#include <string>
#include <vector>

#include "teleop/drivers/can_schedule.hpp"

namespace teleop::config {

struct TeleopdConfig;
struct AxisConfig;
struct CanopenConfig;

// What the analysis assumes where the file declares nothing, and what it adds.
namespace schedule_default {
inline constexpr double response_us = 300.0;          // SYNC to TPDO of a real drive or sensor (vendors: 100-300 us)
inline constexpr double adapter_latency_us = 20.0;    // a real interface (PCIe/on-board; USB adapters take far more)
inline constexpr double compute_us = 50.0;            // feedback deadline to RPDOs written (docs/measurements.md: p99 12 us)
inline constexpr double deadline_margin_us = 50.0;    // derived deadline = latest feedback + this (receive path)
}  // namespace schedule_default

// A device's SYNC-to-TPDO time: the window its TPDOs are queued in after the SYNC's end.
struct ResponseTime {
  double best_us = 0.0;
  double worst_us = 0.0;
  bool declared = false;  // false: the default above
  bool operator==(const ResponseTime&) const = default;
};

enum class FrameRole : std::uint8_t {
  sync,
  feedback,    // a TPDO teleopd waits for (TPDO1, the force TPDOs, TPDO2 where its velocity is used)
  unread,      // a TPDO on the bus that nobody reads (TPDO2 of a drive that keeps its own mapping)
  command,     // RPDO1
};

struct AnalysedFrame {
  std::string label;         // "node 3 TPDO1", "SYNC"
  std::uint16_t cob_id = 0;
  std::uint32_t bits = 0;    // worst-case stuffing
  FrameRole role = FrameRole::sync;
  std::int64_t release_earliest_ns = 0;  // after teleopd's SYNC write
  std::int64_t release_latest_ns = 0;
  std::int64_t latest_end_ns = drivers::kNoBound;  // after teleopd's SYNC write
};

struct BusSchedule {
  std::string bus;
  std::vector<AnalysedFrame> frames;    // SYNC, the TPDOs, the RPDOs (identifier order within each)
  std::int64_t adapter_latency_ns = 0;
  std::string adapter_latency_source;   // "declared" or "default ..."
  std::int64_t feedback_complete_ns = 0;   // latest feedback end + adapter latency
  std::int64_t feedback_alone_ns = 0;      // the same with the TPDOs alone: what a derived deadline is built from
  std::size_t latest_feedback = 0;         // index into frames
  std::int64_t rpdo_release_ns = 0;        // feedback deadline + compute budget
  std::size_t last_frame = 0;              // the frame that ends last (index into frames)
  [[nodiscard]] std::int64_t last_end_ns() const noexcept { return frames.empty() ? 0 : frames[last_frame].latest_end_ns; }
};

struct CanScheduleReport {
  std::vector<BusSchedule> buses;          // in the config's order
  std::int64_t period_ns = 0;
  std::int64_t feedback_deadline_ns = 0;   // the one used
  bool deadline_derived = false;           // from the analysis (true) or canopen.feedback_deadline_us
  std::int64_t derived_deadline_ns = 0;    // what the rule gives, also when one is configured
};

// The analysis of `config`'s buses; with `derive_deadline`, the feedback deadline is the rule's
// (latest feedback + the margin, rounded up to whole us), else config.canopen.feedback_deadline_us.
// Refuses nothing: the reader's check (check_can_schedule in teleopd_config.cpp) does. For a later
// comparison with a simulated bus: every frame's latest_end_ns, relative to the SYNC.
[[nodiscard]] CanScheduleReport analyse_schedule(const TeleopdConfig& config, bool derive_deadline);
// The same, as the loaded config has it (its deadline derived or configured).
[[nodiscard]] CanScheduleReport can_schedule(const TeleopdConfig& config);

// Whether a drive sends TPDO2 (velocity + torque actual): when its axis uses the drive's velocity,
// or when teleopd does not write the mapping (the drive's own then stays, TPDO2 included). The one
// rule for the boot plan (disabled through 0x1801:01 bit 31), the bus load and the analysis.
[[nodiscard]] bool sends_tpdo2(const AxisConfig& axis, const CanopenConfig& canopen) noexcept;
[[nodiscard]] std::string tpdo2_reason(const AxisConfig& axis, const CanopenConfig& canopen);

// The timeline `teleopd --check-config` prints for one bus (one line per frame, then the summary).
[[nodiscard]] std::string describe_schedule(const CanScheduleReport& report, const BusSchedule& bus);

}  // namespace teleop::config
