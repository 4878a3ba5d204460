// Teleoperation's set-up and the calls of other threads: construction, the peer link and the
// calibration, the requests and the retune mailbox, the stop message. The cycle's own sequence is
// teleoperation.cpp.
#include <algorithm>
#include <cmath>

#include "teleop/control/parameter_error.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

namespace cia402 = drivers::cia402;

Teleoperation::Teleoperation(TeleoperationParams params, std::vector<BusPort> buses, SimPeer* sim,
                             const Clock& clock, SampleRing* samples, CanLogRing* can_log)
    : params_(std::move(params)), buses_(std::move(buses)), sim_(sim), clock_(clock), samples_(samples),
      can_log_(can_log), period_ns_(std::llround(params_.controller.period_s * 1e9)),
      feedback_(buses_, params_.canopen.cob_ids, clock, can_log) {
  if (buses_.size() != params_.buses) throw Error(ErrorKind::usage, "one BusPort per configured bus");
  const int joints = params_.controller.joints;
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const auto& axes = master ? params_.master : params_.slave;
    const bool here = params_.drives_side(master);
    if (axes.size() != (here ? static_cast<std::size_t>(joints) : 0U)) {
      throw Error(ErrorKind::usage, "one axis per joint and side (none for the side the other teleopd drives)");
    }
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const auto& a = axes[j];
      if (a.bus >= buses_.size()) throw Error(ErrorKind::usage, "an axis on a bus without a BusPort");
      AxisIo io(a.units, params_.relative_reference, a.position_offset, a.use_drive_velocity);
      axes_.push_back(std::make_unique<Axis>(a.drive, io, a.bus, master, static_cast<int>(j)));
      feedback_.add_drive(axes_.back()->client, axes_.back()->bus, a.use_drive_velocity);
      fleet_.add(axes_.back()->client);
    }
  }
  if (params_.force_sensor) {
    if (params_.force_sensor->bus >= buses_.size()) throw Error(ErrorKind::usage, "a force sensor on a bus without a BusPort");
    force_sensor_.emplace(params_.force_sensor->sensor);
    force_bus_ = params_.force_sensor->bus;
    feedback_.set_force_sensor(*force_sensor_, force_bus_);
    tare_.emplace(joints, params_.force_sensor->tare);
  }
  if (!params_.side) {
    pair_ = std::make_unique<PairCycle>(params_.controller);
    active_ = pair_.get();
  } else {
    if (params_.peer_timeout_ns <= 0) throw Error(ErrorKind::usage, "role master or slave needs a peer timeout");
    // Records numbered from this start's time in microseconds: a restarted teleopd numbers above
    // its predecessor, so the peer takes it as new (control/energy_exchange.hpp, first_sequence).
    control::ExchangeSettings exchange = params_.exchange;
    exchange.first_sequence = static_cast<std::uint64_t>(std::max<std::int64_t>(0, clock_.realtime_ns() / 1000));
    side_ = std::make_unique<SideCycle>(*params_.side, params_.controller, exchange, clock_, totals_);
    active_ = side_.get();
  }
  if (!params_.engage_at_start || params_.deadman) active_->request_engage(false);  // station.engage: command, input
  // A station input's drive, by axis (add_drive's order, as the feedback collector's).
  const auto input_axis = [&](const TeleoperationParams::Input& in, const char* what) {
    for (std::size_t i = 0; i < axes_.size(); ++i) {
      if (axes_[i]->master == in.master && axes_[i]->joint == in.joint && in.bit <= 31) return static_cast<int>(i);
    }
    throw Error(ErrorKind::usage, std::string(what) + " is on a drive this teleopd does not have, or past bit 31");
  };
  if (params_.deadman) {
    deadman_axis_ = input_axis(*params_.deadman, "the dead-man input");
    deadman_input_ = StationInputReader(params_.deadman->bit);
    feedback_.wait_for_inputs(static_cast<std::size_t>(deadman_axis_));
    deadman_.store(InputState::lost, std::memory_order_release);
  }
  if (params_.clutch) {
    if (side_ != nullptr) throw Error(ErrorKind::usage, "the clutch input with a role (one teleopd only for now)");
    clutch_axis_ = input_axis(*params_.clutch, "the clutch input");
    clutch_input_ = StationInputReader(params_.clutch->bit);
    feedback_.wait_for_inputs(static_cast<std::size_t>(clutch_axis_));
  }
  // The controller refuses more joints than it holds; the cycle's facts are sized the same.
  if (joints > control::kMaxJoints) throw Error(ErrorKind::usage, "more joints than control::kMaxJoints");
  for (auto* v : {&measurements_.master_position, &measurements_.slave_position, &measurements_.interaction_force,
                  &measurements_.master_velocity, &measurements_.slave_velocity, &commanded_master_,
                  &commanded_slave_, &force_reading_}) {
    v->setZero(joints);
  }
}

void Teleoperation::set_peer_link(PeerLink* link) {
  if (!side_ || link == nullptr) throw Error(ErrorKind::usage, "a peer link is for role master or slave only");
  side_->set_link(link);
}

Teleoperation::~Teleoperation() = default;

const cia402::DriveClient& Teleoperation::drive(bool master, int joint) const noexcept {
  for (const auto& axis : axes_) {
    if (axis->master == master && axis->joint == joint) return axis->client;
  }
  return axes_.front()->client;  // not one of this teleopd's axes (role master or slave): a misuse
}

std::string Teleoperation::stop_message() const {
  const StopRecord r = stop_record_.read();
  StopContext context{.force_sensor = force_sensor_.has_value(),
                      .feedback_deadline_us = params_.canopen.feedback_deadline_us,
                      .peer_timeout_ns = params_.peer_timeout_ns,
                      .peer_refusal = std::nullopt};
  if (r.axis >= 0) {
    const auto& axis = *axes_[static_cast<std::size_t>(r.axis)];  // immutable identity
    context.master = axis.master;
    context.joint = axis.joint;
    context.drive = &axis.client;
  }
  if (r.cause == StopCause::peer_refused && side_ && side_->link()) context.peer_refusal = side_->link()->last_refusal();
  return format_stop_message(r, context);
}

void Teleoperation::request_safe_stop(StopCause cause) noexcept {
  enable_requested_.store(false, std::memory_order_release);  // a stop wins over an enable in flight
  requested_stop_.store(cause, std::memory_order_release);
}
void Teleoperation::request_enable() noexcept { enable_requested_.store(true, std::memory_order_release); }
void Teleoperation::request_shutdown() noexcept { shutdown_requested_.store(true, std::memory_order_release); }

std::int64_t Teleoperation::tare_window_ns() const noexcept {
  return tare_ ? static_cast<std::int64_t>(tare_->settings().window_samples) * period_ns_ : 0;
}

bool Teleoperation::post_retune(const control::ControllerParameters& params) {
  // Checked here, so that the cycle only copies (params_ never change after construction).
  control::BilateralController::check_retune(params_.controller, params);
  Mailbox expected = Mailbox::free;
  if (!retune_state_.compare_exchange_strong(expected, Mailbox::writing, std::memory_order_acquire)) return false;
  retune_params_ = params;
  retune_state_.store(Mailbox::ready, std::memory_order_release);
  return true;
}

void Teleoperation::set_calibration(std::vector<control::CalibrationController*> per_axis) {
  if (per_axis.size() != axes_.size()) throw Error(ErrorKind::usage, "one calibration entry per axis");
  std::vector<CalibrationCycle::Axis> axes;
  for (std::size_t i = 0; i < axes_.size(); ++i) axes.push_back({axes_[i]->master, axes_[i]->joint, per_axis[i]});
  CycleController& base = pair_ ? static_cast<CycleController&>(*pair_) : *side_;
  calibration_ = std::make_unique<CalibrationCycle>(std::move(axes), params_.controller.joints,
                                                    force_sensor_.has_value(), base);
  active_ = calibration_.get();
}

std::string Teleoperation::clutch_refusal(bool clutch) const {
  if (calibration_) return "clutch: teleopd calibrate has no operator's station";
  if (has_clutch_input()) return "clutch: the clutch is the pedal's (station.inputs.clutch): it wins over teleopctl";
  if (!has_clutch()) {
    return "clutch: one teleopd only for now (with role master or slave the clutch would have to reach the "
           "slave's PC, and the peer link does not carry it); use disengage and engage";
  }
  const StationState s = station();
  if (clutch && !control::EngageGate::clutch_acts_in(s)) {
    return std::string("clutch on: the station is ") + to_string(s) +
           " (the clutch acts while aligning or engaged: teleopctl engage first)";
  }
  return {};
}

}  // namespace teleop::daemon
