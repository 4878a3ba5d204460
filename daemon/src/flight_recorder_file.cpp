#include "teleop/daemon/flight_recorder_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>

#include "teleop/daemon/trace_writer.hpp"
#include "teleop/json.hpp"

namespace teleop::daemon {
namespace {

void append_names(std::string& out, const char* name, int joints) {
  for (int j = 0; j < joints; ++j) {
    out += name;
    if (joints > 1) out += "_" + std::to_string(j);
    out += ',';
  }
}

void append_joints(std::string& out, const FlightRow::Joints<double>& v, int joints) {
  for (int j = 0; j < joints; ++j) {
    append_csv_number(out, v[static_cast<std::size_t>(j)]);
    out += ',';
  }
}

// A drive's value by joint, empty where that side has no drive here or the drive sent none (NaN).
void append_drives(std::string& out, const FlightRow::Joints<double>& v, int axes, int joints) {
  for (int j = 0; j < joints; ++j) {
    if (j < axes && std::isfinite(v[static_cast<std::size_t>(j)])) append_csv_number(out, v[static_cast<std::size_t>(j)]);
    out += ',';
  }
}

// A per-axis fact by joint, empty where that side has no drive here.
template <typename T, std::size_t N>
void append_axes(std::string& out, const std::array<T, N>& v, int first, int axes, int joints) {
  for (int j = 0; j < joints; ++j) {
    if (j < axes) out += std::to_string(static_cast<unsigned long long>(v[static_cast<std::size_t>(first + j)]));
    out += ',';
  }
}

}  // namespace

std::string flight_axis_name(const FlightRow& row, int axis) {
  if (axis < 0) return {};
  return axis < row.master_axes ? "master axis " + std::to_string(axis)
                                : "slave axis " + std::to_string(axis - row.master_axes);
}

std::string last_stop_columns(int joints) {
  std::string h = "time_s,cycle,state,station,";
  append_names(h, "master_position_m", joints);
  append_names(h, "slave_position_m", joints);
  append_names(h, "master_velocity_m_s", joints);
  append_names(h, "slave_velocity_m_s", joints);
  append_names(h, "environment_force_N", joints);
  append_names(h, "master_held_cycles", joints);
  append_names(h, "slave_held_cycles", joints);
  h += "force_held_cycles,";
  append_names(h, "master_force_N", joints);
  append_names(h, "slave_force_N", joints);
  append_names(h, "master_force_actual_N", joints);
  append_names(h, "slave_force_actual_N", joints);
  h += "tank_J,reclaimed_J,damper_energy_J,injected_master_J,injected_slave_J,";
  append_names(h, "master_booked_J", joints);
  append_names(h, "slave_booked_J", joints);
  append_names(h, "master_drive_down", joints);
  append_names(h, "slave_drive_down", joints);
  append_names(h, "master_emcy", joints);
  append_names(h, "slave_emcy", joints);
  h += "foreign_frames,stepped,finite,stop_cause,stop_axis\n";
  return h;
}

std::string last_stop_row(const FlightRow& row, int joints, std::int64_t origin_ns) {
  std::string r;
  r.reserve(512);
  append_csv_number(r, static_cast<double>(row.time_ns - origin_ns) / 1e9);
  r += ',' + std::to_string(row.cycle) + ',' + to_string(row.state) + ',' + control::to_string(row.station) + ',';
  append_joints(r, row.master_position, joints);
  append_joints(r, row.slave_position, joints);
  append_joints(r, row.master_velocity, joints);
  append_joints(r, row.slave_velocity, joints);
  append_joints(r, row.force, joints);
  append_axes(r, row.held_cycles, 0, row.master_axes, joints);
  append_axes(r, row.held_cycles, row.master_axes, row.slave_axes, joints);
  r += std::to_string(row.force_held_cycles) + ',';
  append_joints(r, row.master_torque, joints);
  append_joints(r, row.slave_torque, joints);
  append_drives(r, row.master_torque_actual, row.master_axes, joints);
  append_drives(r, row.slave_torque_actual, row.slave_axes, joints);
  for (const double v : {row.tank, row.reclaimed, row.damper_extracted, row.injected_master, row.injected_slave}) {
    append_csv_number(r, v);
    r += ',';
  }
  append_joints(r, row.master_booked, joints);
  append_joints(r, row.slave_booked, joints);
  append_axes(r, row.drive_down, 0, row.master_axes, joints);
  append_axes(r, row.drive_down, row.master_axes, row.slave_axes, joints);
  append_axes(r, row.emergency, 0, row.master_axes, joints);
  append_axes(r, row.emergency, row.master_axes, row.slave_axes, joints);
  r += std::to_string(row.foreign_frames) + ',' + (row.stepped ? "1," : "0,") + (row.finite ? "1," : "0,");
  // The causes' texts hold no comma or quote (stop_cause.hpp): no quoting needed.
  if (row.cause != StopCause::none) r += to_string(row.cause);
  r += ',' + flight_axis_name(row, row.cause_axis) + '\n';
  return r;
}

std::string last_stop_header(const FlightRecorder& recorder, const std::string& message) {
  const auto rows = recorder.rows();
  const FlightRow last = rows.size() ? rows[rows.size() - 1] : FlightRow{};
  char utc[32] = "";
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  if (gmtime_r(&now, &tm) != nullptr) std::strftime(utc, sizeof utc, "%Y-%m-%dT%H:%M:%SZ", &tm);
  std::string h = "# {\"cause\": ";
  json::append_quoted(h, to_string(last.cause));
  h += ", \"cycle\": " + std::to_string(last.cycle) + ", \"time_s\": ";
  json::append_number(h, static_cast<double>(last.time_ns - recorder.origin_ns()) / 1e9);
  h += ", \"axis\": ";
  const std::string axis = flight_axis_name(last, last.cause_axis);
  if (axis.empty()) {
    h += "null";
  } else {
    json::append_quoted(h, axis);
  }
  h += ", \"message\": ";
  json::append_quoted(h, message);
  h += ", \"rows\": " + std::to_string(rows.size()) + ", \"joints\": " + std::to_string(last.joints) +
       ", \"missed_cycles\": " + std::to_string(recorder.missed()) + ", \"written_utc\": ";
  json::append_quoted(h, utc);
  h += "}\n";
  return h;
}

bool write_last_stop(const std::string& path, const FlightRecorder& recorder, const std::string& message,
                     std::string& error) {
  const auto rows = recorder.rows();
  if (rows.size() == 0 || rows[rows.size() - 1].cause == StopCause::none) {
    error = "the flight recorder holds no stop";
    return false;
  }
  const int joints = rows[rows.size() - 1].joints;
  const std::string tmp = path + ".tmp";
  std::ofstream out(tmp, std::ios::trunc);
  if (!out) {
    error = "cannot create " + tmp + ": " + std::strerror(errno);
    return false;
  }
  out << last_stop_header(recorder, message) << last_stop_columns(joints);
  for (std::size_t i = 0; i < rows.size(); ++i) out << last_stop_row(rows[i], joints, recorder.origin_ns());
  out.close();
  if (out.fail()) {
    error = "writing " + tmp + " failed (disk full?)";
    std::remove(tmp.c_str());
    return false;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    error = "rename from " + tmp + " failed: " + std::strerror(errno);
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace teleop::daemon
