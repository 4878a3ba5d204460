#include "teleop/daemon/calibration_report.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleop/error.hpp"
#include "teleop/json.hpp"

namespace teleop::daemon {
namespace {

std::string g(double v) {
  if (!std::isfinite(v)) return "null";
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

std::string hex(std::uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08X", v);
  return text;
}

using json::quote;
// JSON numbers (calibration.json); g() above is the YAML fragment's and the log's 6 digits.
std::string jn(double v) { return json::number(v); }

std::string side(bool master) { return master ? "master" : "slave"; }

std::string identity_text(const std::optional<DriveIdentity>& id) {
  if (!id) return "drive identity not reported";
  return "drive 0x1018 vendor " + hex(id->vendor) + " product " + hex(id->product) + " serial " + hex(id->serial);
}

std::string estimate_json(const control::Estimate& e, const char* bound) {
  return "{\"estimate\": " + jn(e.estimate) + ", \"" + bound + "\": " + jn(e.bound) +
         ", \"standard_error\": " + jn(e.standard_error) + "}";
}

const AxisCalibration* find(const CalibrationReport& r, bool master, int axis) {
  for (const auto& a : r.axes) {
    if (a.master == master && a.axis == axis) return &a;
  }
  return nullptr;
}

// The axis's load model as the config takes it (devices.<side>.axes[].load), one line.
std::string load_line(const control::LoadFit& l) {
  std::string text = "load: {offset: " + g(l.model.offset);
  if (l.gravity) text += ", gravity: {amplitude: " + g(l.model.amplitude) + ", phase: " + g(l.model.phase) + "}";
  return text + ", error_bound: " + g(l.model.error_bound) + "}";
}

std::string load_json(const control::LoadFit& l) {
  const auto est = [](const control::Estimate& e) {
    return "{\"estimate\": " + jn(e.estimate) + ", \"standard_error\": " + jn(e.standard_error) + "}";
  };
  return "{\"fitted\": " + std::string(l.fitted ? "true" : "false") + ", \"written\": " + (l.written ? "true" : "false") +
         ", \"gravity\": " + (l.gravity ? "true" : "false") + ", \"offset\": " + est(l.offset) +
         ", \"amplitude\": " + est(l.amplitude) + ", \"phase\": " + est(l.phase) +
         ", \"error_bound\": " + jn(l.model.error_bound) + ", \"band\": " + jn(l.band) + ", \"spread\": " + jn(l.spread) +
         ", \"span\": " + jn(l.span) + ", \"window\": [" + jn(l.window_min) + ", " + jn(l.window_max) +
         "], \"observations\": " + std::to_string(l.observations) + "}";
}

bool usable(const AxisCalibration* a) { return a != nullptr && a->result.ok && a->status.phase == control::CalibrationPhase::done; }

std::string why_not(const AxisCalibration* a) {
  if (a == nullptr) return "not calibrated";
  if (a->status.phase != control::CalibrationPhase::done) {
    return "stopped: " + std::string(to_string(a->status.stop)) + " (" + g(a->status.stop_value) + ")";
  }
  return a->result.failure;
}

void write_file(const std::filesystem::path& file, const std::string& text) {
  const std::filesystem::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw Error(ErrorKind::system, tmp.string() + ": cannot write: " + std::strerror(errno));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error(ErrorKind::system, file.string() + ": cannot rename from .tmp: " + ec.message());
}

}  // namespace

std::string utc_timestamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return text;
}

std::string calibration_yaml(const CalibrationReport& r) {
  std::ostringstream o;
  o << "# teleopd calibrate" << (r.quick ? " --quick" : "") << ", " << r.date << ", config " << r.config << "\n"
    << "# Paste under `passivity:` (replacing its `friction:`), check with `teleopd --check-config FILE`.\n"
    << "# Bounds are one-sided 95 %: friction from below (too high a value credits the tank with energy\n"
    << "# never dissipated), noise from above. A load it saw is offered per axis as the line to add to\n"
    << "# that axis (devices.<side>.axes[]), its error_bound covering the fit's band and residuals.\n";
  bool all = true;
  for (int j = 0; j < r.joints; ++j) all = all && usable(find(r, false, j));
  std::ostringstream friction;
  if (!all) {
    for (int j = 0; j < r.joints; ++j) {
      const auto* a = find(r, false, j);
      if (!usable(a)) o << "# passivity.friction not written: slave axis " << j << " " << why_not(a) << "\n";
    }
  }
  for (int j = 0; all && j < r.joints; ++j) {
    const auto& a = *find(r, false, j);
    const auto& f = a.result.fit;
    const auto& n = a.result.noise;
    const auto& w = a.result.written;
    const std::string lead = r.joints == 1 ? "    " : "      ";
    const std::string first = r.joints == 1 ? "    " : "    - ";
    friction << "    # slave axis " << j << ", " << identity_text(a.identity) << "; " << g(a.device_time_s)
             << " s of device time\n";
    friction << first << "coulomb: " << g(w.coulomb) << "   # min over both directions and the velocity range "
             << "of the sliding friction's lower bound\n";
    friction << lead << "# fit I+ " << g(f.coulomb_positive.estimate) << " +- " << g(f.coulomb_positive.standard_error)
             << " (lower bound " << g(f.coulomb_positive.bound) << "), I- " << g(f.coulomb_negative.estimate) << " +- "
             << g(f.coulomb_negative.standard_error) << " (lower bound " << g(f.coulomb_negative.bound) << ")";
    if (f.stribeck_below > 0.0) {
      friction << "; Stribeck below " << g(f.stribeck_below) << ", breakaway >= " << g(f.breakaway_positive) << " / "
               << g(f.breakaway_negative);
    }
    friction << "\n";
    friction << lead << "coulomb_negative: " << g(w.coulomb_negative) << "   # I-'s lower bound\n";
    friction << lead << "viscous: " << g(w.viscous) << "   # fit " << g(f.viscous.estimate) << " +- "
             << g(f.viscous.standard_error) << ", lower bound " << g(f.viscous.bound) << "\n";
    friction << lead << "quantization_step: " << g(w.quantization_step) << "   # one count (counts_per_unit, gear ratio)\n";
    friction << lead << "noise_sigma: " << g(w.noise_sigma) << "   # sigma " << g(n.sigma.estimate)
             << ", upper bound " << g(n.sigma.bound) << (n.quantization_dominated ? ", quantization-dominated" : "")
             << "\n";
    if (a.identity) {  // compared with the drive's 0x1018 at boot (safety.require_calibrated_drive)
      friction << lead << "calibrated_on: {vendor: " << hex(a.identity->vendor) << ", product: " << hex(a.identity->product)
               << ", serial: " << hex(a.identity->serial) << "}\n";
    }
    for (const auto& note : a.result.notes) friction << lead << "# " << note << "\n";
    // A devices key, not passivity.friction: for the user to add (the notes say why when none is).
    if (n.drive_velocity_samples > 0 && !n.drive_velocity_quantization_dominated) {
      friction << lead << "# for devices.slave.axes[" << j << "]: velocity_noise_sigma: " << g(n.drive_velocity_sigma.bound)
               << ", velocity_lag_ms: (the drive's velocity filter)\n";
    }
    if (a.result.load.written) friction << lead << "# for devices.slave.axes[" << j << "]: " << load_line(a.result.load) << "\n";
  }
  std::ostringstream encoder;
  bool any_master = false;
  for (int j = 0; j < r.joints; ++j) any_master = any_master || find(r, true, j) != nullptr;
  bool masters = any_master;
  for (int j = 0; any_master && j < r.joints; ++j) masters = masters && usable(find(r, true, j));
  if (any_master && !masters) o << "# passivity.master_encoder not written: a master axis did not finish\n";
  for (int j = 0; masters && j < r.joints; ++j) {
    const auto& a = *find(r, true, j);
    const auto& w = a.result.written;
    encoder << (r.joints == 1 ? "    " : "    - ") << "# master axis " << j << ", " << identity_text(a.identity) << "\n"
            << (r.joints == 1 ? "    " : "      ") << "quantization_step: " << g(w.quantization_step) << "\n"
            << (r.joints == 1 ? "    " : "      ") << "noise_sigma: " << g(w.noise_sigma) << "   # sigma "
            << g(a.result.noise.sigma.estimate) << ", upper bound\n";
    if (a.result.load.written) {
      encoder << (r.joints == 1 ? "    " : "      ") << "# for devices.master.axes[" << j << "]: " << load_line(a.result.load)
              << "\n";
    }
  }
  if (all || masters) o << "passivity:\n";
  if (all) o << "  friction:\n" << friction.str();
  if (masters) o << "  master_encoder:\n" << encoder.str();
  return o.str();
}

std::string calibration_json(const CalibrationReport& r) {
  std::ostringstream o;
  o << "{\n  \"date\": " << quote(r.date) << ",\n  \"config\": " << quote(r.config)
    << ",\n  \"quick\": " << (r.quick ? "true" : "false") << ",\n  \"axes\": [";
  for (std::size_t i = 0; i < r.axes.size(); ++i) {
    const auto& a = r.axes[i];
    const auto& res = a.result;
    o << (i ? "," : "") << "\n    {\"side\": " << quote(side(a.master)) << ", \"axis\": " << a.axis
      << ", \"ok\": " << (usable(&a) ? "true" : "false") << ", \"failure\": " << quote(usable(&a) ? "" : why_not(&a))
      << ",\n     \"phase\": " << quote(std::string(to_string(a.status.phase))) << ", \"stop\": "
      << quote(std::string(to_string(a.status.stop))) << ", \"device_time_s\": " << jn(a.device_time_s);
    if (a.identity) {
      o << ",\n     \"identity\": {\"vendor\": " << a.identity->vendor << ", \"product\": " << a.identity->product
        << ", \"serial\": " << a.identity->serial << "}";
    }
    o << ",\n     \"coulomb\": " << estimate_json(res.fit.coulomb_positive, "lower_bound")
      << ",\n     \"coulomb_negative\": " << estimate_json(res.fit.coulomb_negative, "lower_bound")
      << ",\n     \"viscous\": " << estimate_json(res.fit.viscous, "lower_bound")
      << ",\n     \"breakaway\": {\"positive\": " << jn(res.fit.breakaway_positive) << ", \"negative\": "
      << jn(res.fit.breakaway_negative) << ", \"stribeck_below\": " << jn(res.fit.stribeck_below) << "}"
      << ",\n     \"noise_sigma\": " << estimate_json(res.noise.sigma, "upper_bound")
      << ",\n     \"load\": " << load_json(res.load)
      << ",\n     \"drive_velocity_sigma\": "
      << (res.noise.drive_velocity_samples > 0 ? estimate_json(res.noise.drive_velocity_sigma, "upper_bound") : "null")
      << ", \"drive_velocity_quantization_dominated\": "
      << (res.noise.drive_velocity_quantization_dominated ? "true" : "false")
      << ",\n     \"quantization_step\": " << jn(res.noise.quantization_step)
      << ", \"quantization_dominated\": " << (res.noise.quantization_dominated ? "true" : "false")
      << ",\n     \"drift\": {\"per_s\": " << jn(res.noise.drift) << ", \"standard_error\": " << jn(res.noise.drift_standard_error)
      << "}, \"birge_ratio\": " << jn(res.fit.birge_ratio) << ", \"dof\": " << jn(res.fit.dof)
      << ",\n     \"ripple\": {\"amplitude\": " << jn(res.ripple.amplitude) << ", \"significant\": "
      << (res.ripple.significant ? "true" : "false") << ", \"position\": [";
    for (std::size_t k = 0; k < res.ripple.position.size(); ++k) o << (k ? ", " : "") << jn(res.ripple.position[k]);
    o << "], \"residual\": [";
    for (std::size_t k = 0; k < res.ripple.residual.size(); ++k) o << (k ? ", " : "") << jn(res.ripple.residual[k]);
    o << "]},\n     \"noise_histogram\": {\"centre\": [";
    for (std::size_t k = 0; k < res.noise.histogram_centre.size(); ++k) o << (k ? ", " : "") << jn(res.noise.histogram_centre[k]);
    o << "], \"count\": [";
    for (std::size_t k = 0; k < res.noise.histogram_count.size(); ++k) o << (k ? ", " : "") << res.noise.histogram_count[k];
    o << "]},\n     \"segments\": [";
    for (std::size_t k = 0; k < res.segments.size(); ++k) {
      const auto& s = res.segments[k];
      o << (k ? "," : "") << "\n       {\"index\": " << s.index << ", \"velocity\": " << jn(s.velocity)
        << ", \"measured_velocity\": " << jn(s.measured_velocity) << ", \"mean_torque\": " << jn(s.mean_torque)
        << ", \"standard_error\": " << jn(s.standard_error) << ", \"samples\": " << s.samples
        << ", \"residual\": " << jn(s.residual) << ", \"max_force\": " << jn(s.max_force)
        << ", \"in_fit\": " << (s.in_fit ? "true" : "false") << ", \"stribeck\": " << (s.stribeck ? "true" : "false")
        << ", \"contact\": " << (s.contact ? "true" : "false") << ", \"too_short\": " << (s.too_short ? "true" : "false")
        << "}";
    }
    o << "],\n     \"notes\": [";
    for (std::size_t k = 0; k < res.notes.size(); ++k) o << (k ? ", " : "") << quote(res.notes[k]);
    o << "],\n     \"written\": {\"coulomb\": " << jn(res.written.coulomb) << ", \"coulomb_negative\": "
      << jn(res.written.coulomb_negative) << ", \"viscous\": " << jn(res.written.viscous) << ", \"noise_sigma\": "
      << jn(res.written.noise_sigma) << ", \"quantization_step\": " << jn(res.written.quantization_step) << "}}";
  }
  o << "\n  ],\n  \"written\": {";
  // What the fragment holds, per slave joint (empty when it holds no friction section).
  bool all = true;
  for (int j = 0; j < r.joints; ++j) all = all && usable(find(r, false, j));
  o << "\"friction\": [";
  for (int j = 0; all && j < r.joints; ++j) {
    const auto& w = find(r, false, j)->result.written;
    o << (j ? ", " : "") << "{\"coulomb\": " << jn(w.coulomb) << ", \"coulomb_negative\": " << jn(w.coulomb_negative)
      << ", \"viscous\": " << jn(w.viscous) << ", \"quantization_step\": " << jn(w.quantization_step)
      << ", \"noise_sigma\": " << jn(w.noise_sigma) << "}";
  }
  o << "], \"load\": [";  // per slave joint, null where no model is offered
  for (int j = 0; all && j < r.joints; ++j) {
    const auto& l = find(r, false, j)->result.load;
    o << (j ? ", " : "");
    if (!l.written) {
      o << "null";
      continue;
    }
    o << "{\"offset\": " << jn(l.model.offset) << ", \"amplitude\": " << jn(l.model.amplitude) << ", \"phase\": "
      << jn(l.model.phase) << ", \"error_bound\": " << jn(l.model.error_bound) << "}";
  }
  o << "]}\n}\n";
  return o.str();
}

void write_calibration_report(const CalibrationReport& report, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(ErrorKind::system, dir + ": cannot create the output directory: " + ec.message());
  write_file(std::filesystem::path(dir) / "calibration.yaml", calibration_yaml(report));
  write_file(std::filesystem::path(dir) / "calibration.json", calibration_json(report));
}

std::string plot_command(const std::string& dir, const std::string& plot_script) {
  // Debian's python3 has python3-matplotlib; another one first on PATH (pyenv) may not.
  const std::string python = std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  return python + " '" + plot_script + "' --calibration '" + dir + "/calibration.json' --out '" + dir + "'";
}

std::string calibration_disturbance(std::uint64_t cycles, std::uint64_t overrun_periods) {
  const auto periods = static_cast<double>(cycles + overrun_periods);
  const double share = periods > 0.0 ? static_cast<double>(overrun_periods) / periods : 0.0;
  if (share <= kCalibrationMaxOverrunShare) return {};
  char text[256];
  std::snprintf(text, sizeof text,
                "the cycle was too disturbed for a fit: %.1f %% of its periods overran (at most %.0f %%), which "
                "biases viscous friction upwards; calibrate on an unloaded machine",
                100.0 * share, 100.0 * kCalibrationMaxOverrunShare);
  return text;
}

std::string calibration_status_line(bool master, int axis, const control::CalibrationStatus& s) {
  char text[160];
  const std::string who = side(master) + " axis " + std::to_string(axis);
  if (s.phase == control::CalibrationPhase::stopped && s.stop == control::CalibrationStop::none) {
    // Aborted by the run (a safe stop, Ctrl-C): the phase it reached; the caller names the cause.
    if (s.segment > 0) {
      std::snprintf(text, sizeof text, "%s: stopped by the run in friction segment %d/%d", who.c_str(), s.segment,
                    s.segments);
    } else {
      std::snprintf(text, sizeof text, "%s: stopped by the run in the standstill phase", who.c_str());
    }
  } else if (s.phase == control::CalibrationPhase::stopped) {
    std::snprintf(text, sizeof text, "%s: stopped, %s (%.4g)", who.c_str(), std::string(to_string(s.stop)).c_str(),
                  s.stop_value);
  } else if (s.phase == control::CalibrationPhase::friction) {
    std::snprintf(text, sizeof text, "%s: friction, segment %d/%d, %.0f s left", who.c_str(), s.segment, s.segments,
                  s.time_left_s);
  } else {
    std::snprintf(text, sizeof text, "%s: %s, %.0f s left", who.c_str(), std::string(to_string(s.phase)).c_str(),
                  s.time_left_s);
  }
  return text;
}

}  // namespace teleop::daemon
