// The configuration's CAN schedule (can_schedule.hpp): the cyclic frames of each bus, their
// release windows after the SYNC, the drivers' analysis, the derived feedback deadline, and the
// timeline --check-config prints.
#include "teleop/config/can_schedule.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "config_text.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/can_frame.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"

namespace teleop::config {
namespace {

constexpr auto kStandard = drivers::CanIdFormat::standard_11bit;

std::int64_t ns_of(double us) { return static_cast<std::int64_t>(std::llround(us * 1000.0)); }
std::string us_of(std::int64_t ns) { return num(static_cast<double>(ns) / 1000.0); }

// A frame of the bus and who releases it.
struct Planned {
  AnalysedFrame frame;
  ResponseTime response;  // TPDOs: the device's
};

// Declared, else on a sim bus the emulator's own (mean ± jitter: sim_response_of), else the
// default for a real device.
ResponseTime response_of(const ResponseTime& declared, const BusConfig& bus, const SimResponseTime& emulated) {
  if (declared.declared) return declared;
  if (bus.is_sim()) {
    return {.best_us = std::max(0.0, emulated.mean_us - emulated.jitter_us),
            .worst_us = emulated.mean_us + emulated.jitter_us, .declared = false};
  }
  return {.best_us = 0.0, .worst_us = schedule_default::response_us, .declared = false};
}

std::uint32_t bits_of(std::uint32_t bytes) { return drivers::worst_case_frame_bits(bytes, kStandard); }

std::vector<Planned> frames_of(const TeleopdConfig& cfg, const BusConfig& bus) {
  const auto& ids = cfg.canopen.cob_ids;
  std::vector<Planned> out;
  out.push_back({{.label = "SYNC", .cob_id = ids.sync, .bits = bits_of(0), .role = FrameRole::sync}, {}});
  const auto bytes = [](const drivers::canopen::PdoMapping& m) { return static_cast<std::uint32_t>(m.byte_size()); };
  for (bool master : {true, false}) {
    const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const AxisConfig& a = axes[j];
      if (a.bus != bus.name) continue;
      const std::string node = "node " + std::to_string(a.node);
      const ResponseTime r = response_of(a.response, bus, sim_response_of(cfg, a));
      const auto t1 = drivers::cia402::default_tpdo1(a.node, ids);
      out.push_back({{.label = node + " TPDO1", .cob_id = t1.cob_id, .bits = bits_of(bytes(t1)), .role = FrameRole::feedback}, r});
      if (sends_tpdo2(a, cfg.canopen)) {
        const auto t2 = drivers::cia402::default_tpdo2(a.node, ids);
        out.push_back({{.label = node + " TPDO2", .cob_id = t2.cob_id, .bits = bits_of(bytes(t2)),
                        .role = a.use_drive_velocity ? FrameRole::feedback : FrameRole::unread}, r});
      }
      if (cfg.station_inputs.on(master, static_cast<int>(j))) {
        const auto t3 = drivers::cia402::default_tpdo3(a.node, ids);
        out.push_back({{.label = node + " TPDO3", .cob_id = t3.cob_id, .bits = bits_of(bytes(t3)), .role = FrameRole::feedback}, r});
      }
      const auto r1 = drivers::cia402::default_rpdo1(a.node, ids);
      out.push_back({{.label = node + " RPDO1", .cob_id = r1.cob_id, .bits = bits_of(bytes(r1)), .role = FrameRole::command}, {}});
    }
  }
  if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
    const auto& f = *cfg.devices.force_sensor;
    const auto& s = f.sensor;
    const ResponseTime r = response_of(f.response, bus, sim_force_sensor_response_of(cfg));
    const std::uint32_t per_axis = s.raw_type == drivers::ForceRawType::i16 ? 2 : 4;
    const auto per_frame = static_cast<std::uint32_t>(drivers::CanFrame::kClassicMaxData) / per_axis;
    std::size_t tpdo = s.first_tpdo - 1U;
    for (std::uint32_t first = 0; first < s.axes; first += per_frame, ++tpdo) {
      const auto id = static_cast<std::uint16_t>(ids.tpdo_base[tpdo] + s.node);
      out.push_back({{.label = "node " + std::to_string(s.node) + " force TPDO" + std::to_string(tpdo + 1), .cob_id = id,
                      .bits = bits_of(std::min(per_frame, s.axes - first) * per_axis), .role = FrameRole::feedback}, r});
    }
  }
  return out;
}

// Declared, else on a sim bus the emulated adapter's slower way (sim.bus), else the default.
std::int64_t adapter_latency_ns(const TeleopdConfig& cfg, const BusConfig& bus) {
  if (bus.adapter_latency_us) return ns_of(*bus.adapter_latency_us);
  if (bus.is_sim()) return ns_of(std::max(cfg.sim_bus.adapter_tx_us, cfg.sim_bus.adapter_rx_us));
  return ns_of(schedule_default::adapter_latency_us);
}

// SYNC alone (every frame of the period before is off the wire by the next SYNC: checked), then
// everything else from the SYNC's actual end, so that the SYNC, which released the TPDOs, is not
// counted ahead of them. `rpdo_release_ns`: after teleopd's SYNC write; < 0 leaves the RPDOs out.
BusSchedule analyse_bus(const TeleopdConfig& cfg, const BusConfig& bus, std::int64_t rpdo_release_ns) {
  const std::int64_t period = ns_of(cfg.controller.period_s * 1e6);
  BusSchedule out;
  out.bus = bus.name;
  out.adapter_latency_ns = adapter_latency_ns(cfg, bus);
  out.adapter_latency_source = bus.adapter_latency_us ? "declared"
                               : bus.is_sim()        ? "the emulated adapter's, sim.bus"
                                                     : "default, buses[].adapter_latency_us";
  out.rpdo_release_ns = rpdo_release_ns;
  std::vector<Planned> planned = frames_of(cfg, bus);
  if (rpdo_release_ns < 0) std::erase_if(planned, [](const Planned& p) { return p.frame.role == FrameRole::command; });

  const std::int64_t bit = drivers::bit_time_ns(bus.bitrate);
  drivers::ScheduleInput sync{.frames = {{.id = planned[0].frame.cob_id, .bits = planned[0].frame.bits,
                                          .offset_ns = 0, .jitter_ns = out.adapter_latency_ns, .label = "SYNC"}},
                              .period_ns = period, .bitrate = bus.bitrate};
  const std::int64_t sync_end_latest = drivers::analyse_can_schedule(sync)[0].latest_end_ns;
  const std::int64_t sync_end_earliest = std::int64_t{planned[0].frame.bits} * bit;
  planned[0].frame.release_latest_ns = out.adapter_latency_ns;
  planned[0].frame.latest_end_ns = sync_end_latest;

  drivers::ScheduleInput rest{.frames = {}, .period_ns = period, .bitrate = bus.bitrate};
  for (std::size_t i = 1; i < planned.size(); ++i) {
    AnalysedFrame& f = planned[i].frame;
    drivers::ScheduledFrame s{.id = f.cob_id, .bits = f.bits, .label = f.label};
    if (f.role == FrameRole::command) {
      // Queued at a fixed time after the write of the SYNC: from the SYNC's end that is up to the
      // SYNC's own spread earlier, plus the adapter's latency.
      s.offset_ns = std::max<std::int64_t>(0, rpdo_release_ns - sync_end_latest);
      s.jitter_ns = rpdo_release_ns + out.adapter_latency_ns - sync_end_earliest - s.offset_ns;
      f.release_earliest_ns = rpdo_release_ns;
      f.release_latest_ns = rpdo_release_ns + out.adapter_latency_ns;
    } else {
      s.offset_ns = ns_of(planned[i].response.best_us);
      s.jitter_ns = ns_of(planned[i].response.worst_us) - s.offset_ns;
      f.release_earliest_ns = sync_end_earliest + s.offset_ns;
      f.release_latest_ns = sync_end_latest + s.offset_ns + s.jitter_ns;
    }
    rest.frames.push_back(s);
  }
  const auto responses = drivers::analyse_can_schedule(rest);
  for (std::size_t i = 1; i < planned.size(); ++i) {
    const std::int64_t rel = responses[i - 1].latest_end_ns;
    AnalysedFrame& f = planned[i].frame;
    const std::int64_t origin = f.role == FrameRole::command ? sync_end_earliest : sync_end_latest;
    f.latest_end_ns = rel == drivers::kNoBound ? drivers::kNoBound : origin + rel;
  }
  for (auto& p : planned) out.frames.push_back(std::move(p.frame));
  const auto later = [](std::int64_t a, std::int64_t b) { return a > b; };
  for (std::size_t i = 0; i < out.frames.size(); ++i) {
    const AnalysedFrame& f = out.frames[i];
    if (later(f.latest_end_ns, out.frames[out.last_frame].latest_end_ns)) out.last_frame = i;
    if (f.role == FrameRole::feedback &&
        (out.frames[out.latest_feedback].role != FrameRole::feedback ||
         later(f.latest_end_ns, out.frames[out.latest_feedback].latest_end_ns))) {
      out.latest_feedback = i;
    }
  }
  const std::int64_t latest = out.frames[out.latest_feedback].latest_end_ns;
  out.feedback_complete_ns = latest == drivers::kNoBound ? drivers::kNoBound : latest + out.adapter_latency_ns;
  return out;
}

}  // namespace

bool sends_tpdo2(const AxisConfig& axis, const CanopenConfig& canopen) noexcept {
  return axis.use_drive_velocity || !canopen.write_pdo_mapping;
}

std::string tpdo2_reason(const AxisConfig& axis, const CanopenConfig& canopen) {
  if (axis.use_drive_velocity) return "on the bus: use_drive_velocity reads its velocity actual";
  if (!canopen.write_pdo_mapping) {
    return "on the bus, read by nobody: write_pdo_mapping is false, so the drive keeps its own mapping (with TPDO2 "
           "on); write_pdo_mapping: true disables it";
  }
  return "off: no use_drive_velocity, disabled at boot (0x1801:01 bit 31)";
}

CanScheduleReport analyse_schedule(const TeleopdConfig& cfg, bool derive_deadline) {
  CanScheduleReport report;
  report.period_ns = ns_of(cfg.controller.period_s * 1e6);
  std::int64_t feedback = 0;
  for (const BusConfig& bus : cfg.buses) {
    const std::int64_t complete = analyse_bus(cfg, bus, -1).feedback_complete_ns;
    feedback = complete == drivers::kNoBound ? complete : std::max(feedback, complete);
    if (feedback == drivers::kNoBound) break;
  }
  const std::int64_t margin = ns_of(schedule_default::deadline_margin_us);
  report.derived_deadline_ns =
      feedback == drivers::kNoBound ? drivers::kNoBound : (feedback + margin + 999) / 1000 * 1000;  // whole us
  report.deadline_derived = derive_deadline;
  report.feedback_deadline_ns =
      derive_deadline ? report.derived_deadline_ns : std::int64_t{cfg.canopen.feedback_deadline_us} * 1000;
  const std::int64_t rpdos = report.feedback_deadline_ns == drivers::kNoBound
                                 ? -1
                                 : report.feedback_deadline_ns + ns_of(schedule_default::compute_us);
  for (const BusConfig& bus : cfg.buses) {
    report.buses.push_back(analyse_bus(cfg, bus, rpdos));
    report.buses.back().feedback_alone_ns = analyse_bus(cfg, bus, -1).feedback_complete_ns;
  }
  return report;
}

CanScheduleReport can_schedule(const TeleopdConfig& config) {
  return analyse_schedule(config, config.canopen.feedback_deadline_derived);
}

std::string describe_schedule(const CanScheduleReport& report, const BusSchedule& bus) {
  std::ostringstream o;
  const auto at = [](std::int64_t ns) { return ns == drivers::kNoBound ? std::string("no bound") : us_of(ns); };
  o << "  schedule (worst case, us after teleopd writes the SYNC; cyclic frames only; adapter latency "
    << us_of(bus.adapter_latency_ns) << " us, " << bus.adapter_latency_source << "):\n";
  const auto line = [&](const AnalysedFrame& f) {
    o << "    " << f.label << " " << hex(f.cob_id) << " (" << f.bits << " bits): queued " << us_of(f.release_earliest_ns);
    if (f.release_latest_ns != f.release_earliest_ns) o << ".." << us_of(f.release_latest_ns);
    o << ", ends by " << at(f.latest_end_ns) << (f.role == FrameRole::unread ? " (read by nobody)" : "") << "\n";
  };
  for (const auto& f : bus.frames) {
    if (f.role != FrameRole::command) line(f);
  }
  o << "    feedback complete: " << at(bus.feedback_complete_ns) << " (" << bus.frames[bus.latest_feedback].label
    << " + adapter " << us_of(bus.adapter_latency_ns) << ")\n";
  o << "    feedback deadline: " << at(report.feedback_deadline_ns)
    << (report.deadline_derived
            ? " (derived: the latest feedback of all buses + " + num(schedule_default::deadline_margin_us) +
                  " us margin; canopen.feedback_deadline_us sets it)"
            : " (configured; derived would be " + at(report.derived_deadline_ns) + ")")
    << "\n";
  o << "    compute: " << num(schedule_default::compute_us)
    << " us budget (assumed; measured p99 12 us, docs/measurements.md): RPDOs queued from "
    << at(bus.rpdo_release_ns) << "\n";
  for (const auto& f : bus.frames) {
    if (f.role == FrameRole::command) line(f);
  }
  const std::int64_t last = bus.last_end_ns();
  o << "    margin to the next SYNC (" << us_of(report.period_ns) << "): "
    << (last == drivers::kNoBound ? std::string("none") : us_of(report.period_ns - last) + " us")
    << " (last: " << bus.frames[bus.last_frame].label << ")\n";
  return o.str();
}

}  // namespace teleop::config
