#include "teleop/daemon/control_protocol.hpp"

#include "teleop/json.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>

namespace teleop::daemon {
namespace {

using json::append_number;

template <typename T>
void field(std::string& out, const char* name, T value) {
  out += ",\"";
  out += name;
  out += "\":";
  append_number(out, value);
}

void append_percentiles(std::string& out, const char* name, const LatencyPercentiles& p) {
  out += ",\"";
  out += name;
  out += "\":{\"p50_us\":";
  append_number(out, p.p50_us);
  field(out, "p99_us", p.p99_us);
  field(out, "p999_us", p.p999_us);
  field(out, "max_us", p.max_us);
  field(out, "samples", p.samples);
  out += '}';
}

}  // namespace

std::string status_json(const StatusSnapshot& s) {
  std::string out = "{\"ok\":true,\"state\":";
  out += json::quote(to_string(s.state));
  out += ",\"state_cause\":";
  out += json::quote(s.state_cause);
  out += ",\"station\":";
  out += json::quote(to_string(s.station));
  out += ",\"station_cause\":";
  out += json::quote(to_string(s.station_cause));
  if (s.deadman != InputState::none) {
    out += ",\"deadman\":";
    out += json::quote(to_string(s.deadman));
  }
  out += ",\"last_stop_file\":";
  out += json::quote(s.last_stop_file);
  field(out, "rate_hz", s.rate_hz);
  field(out, "cycles", s.cycles);
  append_percentiles(out, "wakeup_latency", s.wakeup_latency);
  append_percentiles(out, "compute_time", s.compute_time);
  field(out, "missed_feedback", s.missed_feedback);
  field(out, "overruns", s.overruns);
  field(out, "telemetry_dropped", s.telemetry_dropped);
  field(out, "tank", s.tank);
  field(out, "reclaimed", s.reclaimed);
  field(out, "damper_extracted", s.damper_extracted);
  field(out, "injected_master", s.injected_master);
  field(out, "injected_slave", s.injected_slave);
  if (!s.tare.empty()) {
    out += ",\"tare\":";
    out += json::quote(s.tare);
    field(out, "tare_sequence", s.tare_sequence);
    out += s.tare_applied ? ",\"tare_applied\":true" : ",\"tare_applied\":false";
  }
  out += '}';
  return out;
}

std::string result_json(const CommandResult& r) {
  if (!r.ok) return error_json(r.message.empty() ? "refused" : r.message);
  return "{\"ok\":true,\"message\":" + json::quote(r.message) + "}";
}

std::string tunables_json(const std::vector<TunableInfo>& tunables) {
  std::string out = "{\"ok\":true,\"tunables\":[";
  bool first = true;
  for (const TunableInfo& t : tunables) {
    if (!first) out += ',';
    first = false;
    out += "{\"key\":";
    json::append_quoted(out, t.key);
    out += ",\"unit\":";
    json::append_quoted(out, t.unit);
    field(out, "min", t.min);
    field(out, "max", t.max);
    out += t.magnitude ? ",\"magnitude\":true" : ",\"magnitude\":false";
    out += t.per_joint ? ",\"per_joint\":true" : ",\"per_joint\":false";
    out += t.is_switch ? ",\"switch\":true" : ",\"switch\":false";
    out += ",\"what\":";
    json::append_quoted(out, t.what);
    out += ",\"values\":[";
    for (std::size_t i = 0; i < t.values.size(); ++i) {
      if (i > 0) out += ',';
      append_number(out, t.values[i]);
    }
    out += "]}";
  }
  out += "]}";
  return out;
}

std::string error_json(std::string_view message) {
  return "{\"ok\":false,\"error\":" + json::quote(message) + "}";
}

}  // namespace teleop::daemon
