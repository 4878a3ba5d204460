#include "teleop/daemon/control_protocol.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>

namespace teleop::daemon {
namespace {

void append_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";  // JSON has no inf/nan
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  out.append(buf, r.ptr);
}

void append_number(std::string& out, std::uint64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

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

std::string json_quote(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x",
                        static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;  // UTF-8 passes through
        }
    }
  }
  out += '"';
  return out;
}

std::string status_json(const StatusSnapshot& s) {
  std::string out = "{\"ok\":true,\"state\":";
  out += json_quote(to_string(s.state));
  out += ",\"state_cause\":";
  out += json_quote(s.state_cause);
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
  out += '}';
  return out;
}

std::string result_json(const CommandResult& r) {
  if (!r.ok) return error_json(r.message.empty() ? "refused" : r.message);
  return "{\"ok\":true,\"message\":" + json_quote(r.message) + "}";
}

std::string error_json(std::string_view message) {
  return "{\"ok\":false,\"error\":" + json_quote(message) + "}";
}

}  // namespace teleop::daemon
