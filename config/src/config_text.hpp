#pragma once
// Private to config/: how numbers and lists are written in messages and the summary.
#include <cstdio>
#include <string>
#include <vector>

namespace teleop::config {

// %g with 6 significant digits: 1e-07, 0.01, 1000.
inline std::string num(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

inline std::string hex(long v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%03lX", static_cast<unsigned long>(v));
  return text;
}

inline std::string joined(const std::vector<std::string>& items, const char* separator = ", ") {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

inline std::string side_name(bool master) { return master ? "master" : "slave"; }

}  // namespace teleop::config
