// station.inputs and sim.inputs (station_inputs.hpp):
//
//   station:
//     engage: input
//     inputs:
//       deadman: {axis: master 0, bit: 16}   # bit 16 of that drive's 0x60FD, sent in its TPDO3
//       clutch: {axis: master 0, bit: 17}    # the clutch's pedal (one teleopd: no role)
//   sim:
//     inputs:
//       - {at_s: 1.0, axis: master 0, bit: 16, value: true}
#include "station_inputs.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "teleop/drivers/cia402/cyclic.hpp"

namespace teleop::config {
namespace {

// 0x60FD is UNSIGNED32: bits 0..31.
constexpr long kLastInputBit = 8 * static_cast<long>(sizeof(drivers::cia402::DriveFeedback::digital_inputs)) - 1;

std::string axes_here(const TeleopdConfig& cfg) {
  std::string out;
  for (const bool master : {true, false}) {
    const auto n = (master ? cfg.devices.master : cfg.devices.slave).size();
    if (n == 0) continue;
    out += std::string(out.empty() ? "" : " or ") + (master ? "master" : "slave") +
           (n == 1 ? " 0" : " 0.." + std::to_string(n - 1));
  }
  return out;
}

// `axis: master N | slave N`, a drive on this teleopd's buses.
void read_axis(const Section& s, const TeleopdConfig& cfg, bool& master, int& joint) {
  const std::string text = s.text("axis");
  const std::string expected = "master N or slave N, an axis whose drive this teleopd has (" + axes_here(cfg) + ")";
  const auto space = text.find(' ');
  const std::string side = text.substr(0, space);
  const std::string number = space == std::string::npos ? "" : text.substr(space + 1);
  if ((side != "master" && side != "slave") || number.empty() || number.size() > 2 ||
      !std::all_of(number.begin(), number.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
      (number.size() > 1 && number[0] == '0')) {
    s.fail_at("axis", s.found("axis"), expected);
  }
  master = side == "master";
  joint = std::stoi(number);
  const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
  s.require("axis", static_cast<std::size_t>(joint) < axes.size(), expected);
}

StationInput read_input(const Section& s, const TeleopdConfig& cfg) {
  s.allow_only({"axis", "bit"});
  StationInput in;
  read_axis(s, cfg, in.master, in.joint);
  in.bit = static_cast<unsigned>(s.integer_in("bit", 0, kLastInputBit));
  return in;
}

}  // namespace

void read_station_inputs(const Section& root, TeleopdConfig& cfg) {
  if (!root.has("station")) return;
  const Section s = root.child("station");
  cfg.engage_by_input = s.text_or("engage", "at_start") == "input";
  if (s.has("inputs")) {
    const Section in = s.child("inputs");
    in.allow_only({"deadman", "clutch"});
    if (in.has("deadman")) cfg.station_inputs.deadman = read_input(in.child("deadman"), cfg);
    if (in.has("clutch")) cfg.station_inputs.clutch = read_input(in.child("clutch"), cfg);
    const auto& d = cfg.station_inputs.deadman;
    const auto& c = cfg.station_inputs.clutch;
    if (c && cfg.role != Role::local) {
      in.child("clutch").fail_at("axis", in.child("clutch").found("axis"),
                                 "no clutch input with role master or slave (the clutch is one teleopd's only for now)");
    }
    if (d && c && *d == *c) {
      in.child("clutch").fail_at("bit", in.child("clutch").found("bit"), "another bit than the dead-man input's");
    }
    if (d && !cfg.engage_by_input) {
      s.fail_at("engage", s.has("engage") ? s.found("engage") : "nothing (at_start)",
                "input (a dead-man input is configured: station.inputs.deadman)");
    }
  }
  if (cfg.engage_by_input && !cfg.station_inputs.deadman) {
    s.fail_at("engage", s.found("engage"), "at_start or command, or station.inputs.deadman: {axis, bit} with input");
  }
}

std::vector<SimInputEvent> read_sim_inputs(const Section& root, const TeleopdConfig& cfg) {
  std::vector<SimInputEvent> events;
  if (!root.has("sim")) return events;
  const Section s = root.child("sim");
  if (!s.has("inputs")) return events;
  for (const Section& e : s.sequence("inputs")) {
    e.allow_only({"at_s", "axis", "bit", "value"});
    SimInputEvent ev;
    ev.at_s = e.number("at_s");
    e.require("at_s", ev.at_s >= 0.0, "a plant time >= 0 s");
    read_axis(e, cfg, ev.master, ev.joint);
    ev.bit = static_cast<unsigned>(e.integer_in("bit", 0, kLastInputBit));
    ev.value = e.boolean("value");
    events.push_back(ev);
  }
  // In time order (ties in the file's order): the emulator applies them so.
  std::stable_sort(events.begin(), events.end(), [](const SimInputEvent& a, const SimInputEvent& b) { return a.at_s < b.at_s; });
  return events;
}

}  // namespace teleop::config
