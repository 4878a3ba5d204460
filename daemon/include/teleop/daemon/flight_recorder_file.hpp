#pragma once
// last-stop.csv: a frozen flight recorder (flight_recorder.hpp) as a file. Not real-time: the
// supervisor thread, or the main thread after the cycle ended, writes it (it allocates and may
// block on the disk), never the cycle.
//
// Line 1: `# {"cause": ..., "cycle": N, "time_s": T, "axis": ..., "message": ..., "rows": R,
// "joints": J, "missed_cycles": M, "written_utc": ...}`: the stop's cause (StopCause's to_string),
// the cycle that saw it and its time (s since the recorder's first cycle), the axis it names
// (null: none), the stop message, and how many cycles the file holds. Line 2: the column names.
// Then one row per cycle, oldest first; the last is the stop's cycle. Columns (per joint with a
// suffix _0.._N-1 when there are several joints, as in telemetry.csv; SI: m or rad, N or N·m):
//   time_s, cycle, state
//   master_position_m, slave_position_m, master_velocity_m_s, slave_velocity_m_s (the ones the
//     controller used; 0 in a cycle it did not step), environment_force_N
//   master_held_cycles, slave_held_cycles, force_held_cycles: cycles each feedback has been
//     missing (0 = fresh); empty for a side whose drives are not on this teleopd
//   master_force_N, slave_force_N: commanded; master_force_actual_N, slave_force_actual_N: the
//     drives' torque actual (0x6077) of this cycle's feedback (empty without a drive here, and
//     where this cycle's TPDO2 did not come: a drive whose velocity nobody reads sends none)
//   tank_J, reclaimed_J, damper_energy_J, injected_master_J, injected_slave_J (cumulative),
//     master_booked_J, slave_booked_J (each joint's cumulative actuator work in the books)
//   master_drive_down, slave_drive_down, master_emcy, slave_emcy (0/1: the supervisor's facts),
//     foreign_frames, stepped (the controller stepped), finite
//   stop_cause: empty, or the cause on the stop's row; stop_axis: the axis it names, if any
#include <cstdint>
#include <string>

#include "teleop/daemon/flight_recorder.hpp"

namespace teleop::daemon {

// The axis a row's cause names ("slave axis 0"), empty for none.
[[nodiscard]] std::string flight_axis_name(const FlightRow& row, int axis);
[[nodiscard]] std::string last_stop_columns(int joints);
[[nodiscard]] std::string last_stop_row(const FlightRow& row, int joints, std::int64_t origin_ns);
// The first line, for the recorder's last row (its stop), with '\n'.
[[nodiscard]] std::string last_stop_header(const FlightRecorder& recorder, const std::string& message);

// Writes a frozen recorder to `path` (PATH.tmp, checked, renamed: never a truncated file). False,
// with the reason in `error`, when it failed or the recorder holds no stop.
[[nodiscard]] bool write_last_stop(const std::string& path, const FlightRecorder& recorder, const std::string& message,
                                   std::string& error);

}  // namespace teleop::daemon
