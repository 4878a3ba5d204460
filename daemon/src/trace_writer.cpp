#include "teleop/daemon/trace_writer.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <system_error>

namespace teleop::daemon {

// Nine significant digits: enough for µm on metres and mJ on energies without the 17-digit noise
// of a round-trip format. Locale-independent (to_chars), non-finite as nan/inf.
void append_csv_number(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9);
  out.append(buf, r.ptr);
}

namespace {

constexpr const char* kPerJointMaster = "master_position_m";
constexpr const char* kPerJointSlave = "slave_position_m";

void append_joint_names(std::string& out, const char* name, int joints) {
  if (joints == 1) {
    out += name;
    out += ',';
    return;
  }
  for (int j = 0; j < joints; ++j) {
    out += name;
    out += '_';
    out += std::to_string(j);
    out += ',';
  }
}

template <typename Int>
void append_int(std::string& out, Int v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// ns → µs with three decimals, exact (no floating point on the integer).
void append_us(std::string& out, std::int64_t ns) {
  if (ns < 0) {
    out += '-';
    ns = -ns;
  }
  append_int(out, ns / 1000);
  char frac[5] = {'.', static_cast<char>('0' + ns / 100 % 10),
                  static_cast<char>('0' + ns / 10 % 10), static_cast<char>('0' + ns % 10), 0};
  out += frac;
}

void append_joints(std::string& out, const std::array<double, kMaxJoints>& v, int joints,
                   int have) {
  for (int j = 0; j < joints; ++j) {
    if (j < have) append_csv_number(out, v[static_cast<std::size_t>(j)]);
    out += ',';
  }
}

}  // namespace

std::string TraceWriter::header(int joints) {
  std::string h = "time_s,";
  append_joint_names(h, kPerJointMaster, joints);
  append_joint_names(h, kPerJointSlave, joints);
  append_joint_names(h, "environment_force_N", joints);
  append_joint_names(h, "master_force_N", joints);
  append_joint_names(h, "slave_force_N", joints);
  h += "tank_J,damping,torque_scale,reclaimed_J,damper_energy_J,injected_master_J,injected_slave_J,"
       "wakeup_latency_us,compute_us,feedback_arrival_us,missed_feedback,overrun_periods,state,"
       "cycle,station\n";  // station last: columns added later go at the end, for readers by position
  return h;
}

std::string TraceWriter::row(const CycleSample& s, int joints, std::int64_t origin_ns) {
  std::string r;
  r.reserve(256);
  // time_s with exactly 6 decimals (µs), from integer ns so that hours of trace keep resolution.
  const std::int64_t t = s.time_ns - origin_ns;
  const std::int64_t us = (t >= 0 ? t : -t) / 1000;
  if (t < 0) r += '-';
  append_int(r, us / 1'000'000);
  char frac[8];
  std::snprintf(frac, sizeof frac, ".%06lld", static_cast<long long>(us % 1'000'000));
  r += frac;
  r += ',';
  const int have = std::min<int>(s.joints, kMaxJoints);
  append_joints(r, s.master_position, joints, have);
  append_joints(r, s.slave_position, joints, have);
  append_joints(r, s.interaction_force, joints, have);
  append_joints(r, s.master_torque, joints, have);
  append_joints(r, s.slave_torque, joints, have);
  for (double v : {s.tank, s.damping, s.torque_scale, s.reclaimed, s.damper_extracted,
                   s.injected_master, s.injected_slave}) {
    append_csv_number(r, v);
    r += ',';
  }
  append_us(r, s.wakeup_latency_ns);
  r += ',';
  append_us(r, s.compute_ns);
  r += ',';
  if (s.feedback_arrival_ns < 0) {
    r += "-1";
  } else {
    append_us(r, s.feedback_arrival_ns);
  }
  r += ',';
  append_int(r, s.missed_feedback);
  r += ',';
  append_int(r, s.overrun_periods);
  r += ',';
  r += to_string(s.state);
  r += ',';
  append_int(r, s.cycle);
  r += ',';
  r += control::to_string(s.station);
  r += '\n';
  return r;
}

TraceWriter::TraceWriter(const std::string& path, int joints)
    : path_(path), joints_(std::clamp(joints, 1, kMaxJoints)) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr)
    throw std::system_error(errno, std::generic_category(), "trace file " + path);
  // A large buffer: ~250 bytes a row at 1 kHz is one write() every quarter second.
  std::setvbuf(file_, nullptr, _IOFBF, 64 * 1024);
  const std::string h = header(joints_);
  if (std::fwrite(h.data(), 1, h.size(), file_) != h.size()) {
    const int err = errno;
    std::fclose(file_);
    file_ = nullptr;
    throw std::system_error(err, std::generic_category(), "trace file " + path);
  }
}

TraceWriter::~TraceWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

bool TraceWriter::write(const CycleSample& sample) {
  if (failed_) return false;
  if (!have_origin_) {
    origin_ns_ = sample.time_ns;
    have_origin_ = true;
  }
  const std::string r = row(sample, joints_, origin_ns_);
  if (std::fwrite(r.data(), 1, r.size(), file_) != r.size()) failed_ = true;
  if (!failed_) ++rows_;
  return !failed_;
}

bool TraceWriter::flush() {
  if (failed_) return false;
  if (std::fflush(file_) != 0) failed_ = true;
  return !failed_;
}

}  // namespace teleop::daemon
