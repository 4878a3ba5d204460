#pragma once
// JSON text, written once for every output of the project (the run summary, the control
// protocol, the calibration report, teleop-sim's summaries): numbers in the shortest form that
// reads back to the same double, in %g's style (std::to_chars, general: 0.0005, 1e-07), `null`
// for a non-finite one (JSON has no inf or nan); strings quoted with ", \ and control characters escaped, UTF-8 passed through.
// Header-only and std-only, beside teleop/error.hpp: every layer may use it.
#include <charconv>
#include <cmath>
#include <concepts>
#include <cstdio>
#include <string>
#include <string_view>

namespace teleop::json {

inline void append_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general);
  out.append(buf, r.ptr);
}

template <std::integral T>
  requires(!std::same_as<T, bool>)
inline void append_number(std::string& out, T v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

inline void append_quoted(std::string& out, std::string_view text) {
  out += '"';
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char esc[8];
          std::snprintf(esc, sizeof esc, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += esc;
        } else {
          out += c;
        }
    }
  }
  out += '"';
}

[[nodiscard]] inline std::string number(double v) {
  std::string out;
  append_number(out, v);
  return out;
}

template <std::integral T>
  requires(!std::same_as<T, bool>)
[[nodiscard]] inline std::string number(T v) {
  std::string out;
  append_number(out, v);
  return out;
}

[[nodiscard]] inline std::string quote(std::string_view text) {
  std::string out;
  append_quoted(out, text);
  return out;
}

}  // namespace teleop::json
