#pragma once
// CSV trace of CycleSample rows, one per control period, for plotting and offline analysis.
// NOT real-time: runs on the telemetry thread (buffered stdio, may block on the disk).
//
// Columns follow teleop-sim's sec5 trace.csv where the daemon has the quantity, then the
// daemon's timing columns:
//   time_s                 seconds since the trace's first sample (CycleSample::time_ns)
//   master_position_m      measured positions (SI: m, or rad for a rotary joint). The daemon
//   slave_position_m       only knows measurements, so sec5's separate *_measured_m columns and
//                          friction_dissipated_J (needs the true plant) are not written.
//   environment_force_N    the force sensor's interaction force (N, or N·m)
//   master_force_N, slave_force_N   commanded actuator force/torque
//   tank_J, damping, torque_scale, reclaimed_J, damper_energy_J, injected_master_J,
//   injected_slave_J       as in sec5 (energies cumulative, J)
//   wakeup_latency_us, compute_us   this cycle's timing
//   feedback_arrival_us    SYNC to last feedback frame; -1 when feedback was incomplete
//   missed_feedback, overrun_periods, state, cycle
// Per-joint columns: with one joint the names are exactly sec5's; with N > 1 joints every
// per-joint column is repeated with a suffix _0 .. _N-1 (master_position_m_0, ...). The joint
// count is fixed when the writer is created; a sample with another count writes its first
// `joints` values and leaves the rest empty.
#include <cstdint>
#include <cstdio>
#include <string>

#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {

// A number as the CSV files write it (telemetry.csv, last-stop.csv): 9 significant digits, nan/inf.
void append_csv_number(std::string& out, double v);

class TraceWriter {
 public:
  // Opens (truncates) `path` and writes the header. Throws std::system_error naming the path.
  TraceWriter(const std::string& path, int joints);
  ~TraceWriter();
  TraceWriter(const TraceWriter&) = delete;
  TraceWriter& operator=(const TraceWriter&) = delete;

  // False once a write failed (disk full, ...): the caller logs it once and drops the writer.
  [[nodiscard]] bool write(const CycleSample& sample);
  [[nodiscard]] bool flush();
  [[nodiscard]] std::uint64_t rows() const noexcept { return rows_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

  // The header line and one row (with '\n'), as written; `origin_ns` is the time of time_s = 0.
  [[nodiscard]] static std::string header(int joints);
  [[nodiscard]] static std::string row(const CycleSample& sample, int joints,
                                       std::int64_t origin_ns);

 private:
  std::string path_;
  int joints_;
  std::FILE* file_ = nullptr;
  bool have_origin_ = false;
  std::int64_t origin_ns_ = 0;
  std::uint64_t rows_ = 0;
  bool failed_ = false;
};

}  // namespace teleop::daemon
