#include "teleop/daemon/side_cycle.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/daemon/peer_messages.hpp"

namespace teleop::daemon {

SideCycle::SideCycle(control::Side side, const control::ControllerParameters& params,
                     const control::ExchangeSettings& exchange, const Clock& clock, CycleTotals& totals)
    : side_(side, params, exchange), master_(side == control::Side::master), joints_(params.joints), clock_(clock),
      totals_(totals), position_scale_(params.gains.position_scale) {
  for (auto* v : {&in_.position, &in_.velocity, &in_.interaction_force, &state_record_.position,
                  &state_record_.velocity, &state_record_.force, &state_record_.desired_force, &slave_reference_}) {
    v->setZero(joints_);
  }
}

void SideCycle::set_link(PeerLink* link) noexcept {
  link_ = link;
  refused_seen_ = link->refused();  // refusals before the cycle existed are the log's, not a stop
}

CycleStep SideCycle::step(control::Measurements& m) noexcept {
  const bool master = master_;
  in_.position = master ? m.master_position : m.slave_position;
  in_.interaction_force = m.interaction_force;
  in_.periods_elapsed = m.periods_elapsed;
  in_.held = master ? m.master.held : m.slave.held;
  in_.drive_velocity = master ? m.master.drive_velocity : m.slave.drive_velocity;
  in_.velocity = master ? m.master_velocity : m.slave_velocity;  // the drives'
  const bool finite = side_.step(in_, 1e-9 * static_cast<double>(clock_.realtime_ns())) == control::StepStatus::ok;
  const auto& out = side_.output();
  (master ? m.master_velocity : m.slave_velocity) = out.velocity;
  // The other side as the peer last reported it (delayed) stands in for it in the telemetry and
  // in the checks (position error, velocity); before its first state, this side's own.
  if (const control::StateRecord* remote = side_.state_receiver().latest()) {
    (master ? m.slave_position : m.master_position) = remote->position;
    (master ? m.slave_velocity : m.master_velocity) = remote->velocity;
    if (master) m.interaction_force = remote->force;  // the slave's sensor
  } else {
    // This side's own position stands in for the other, scaled as the slave tracks it (no error).
    if (master) {
      m.slave_position = position_scale_.cwiseProduct(in_.position);
    } else {
      m.master_position = in_.position.cwiseQuotient(position_scale_);
    }
    (master ? m.slave_velocity : m.master_velocity) = out.velocity;
  }
  // The position error is the slave's from what it tracks: on the slave side its own reference
  // (the scaled master once engaged, the hold point or the align path before; its own position
  // before the first remote state: no error), on the master side the scaled master, checked
  // engaged only.
  if (master) {
    slave_reference_ = position_scale_.cwiseProduct(m.master_position);
  } else if (side_.state_receiver().latest() != nullptr) {
    slave_reference_ = side_.gate().reference();
  } else {
    slave_reference_ = m.slave_position;
  }
  return CycleStep{.facts = {.finite = finite, .tank = side_.energy().tank,
                             .master_position = joint_values(m.master_position),
                             .slave_position = joint_values(m.slave_position),
                             .master_velocity = joint_values(m.master_velocity),
                             .slave_velocity = joint_values(m.slave_velocity),
                             .slave_reference = joint_values(slave_reference_)},
                   .check_position_error = !master || side_.station_state() == control::StationState::engaged,
                   .master_torque = master ? &out.torque : nullptr,
                   .slave_torque = master ? nullptr : &out.torque,
                   .saturated = static_cast<std::uint64_t>(out.saturated),
                   // the slave side has no master torque
                   .tracking = master ? Tracking::position_and_force : Tracking::position};
}

void SideCycle::push_records() noexcept {
  if (!side_.output().sent) return;
  to_message(side_.state_to_send(), master_, joints_, state_message_);
  if (link_->try_push_state(state_message_)) {
    ++totals_.peer_states_sent;
  } else {
    ++totals_.peer_push_refused;
  }
  energy_message_ = to_message(side_.energy_to_send());
  // Refused by a full ring, the quantum is lost: it has left the tank already, which is safe.
  if (link_->try_push_energy(energy_message_)) {
    ++totals_.peer_energy_sent;
  } else {
    ++totals_.peer_push_refused;
  }
}

PeerExchange SideCycle::exchange(std::int64_t now, bool running) noexcept {
  const double now_s = 1e-9 * static_cast<double>(clock_.realtime_ns());
  // Heard: a state newer than any before (a restarted peer numbers above its predecessor; records
  // that are all old say nothing about the peer now). Energy records alone are not the peer's state.
  PeerExchange result;
  while (link_->poll_state(state_message_)) {
    ++totals_.peer_states_received;
    from_message(state_message_, master_, joints_, state_record_);
    const control::StateRecord& r = state_record_;
    result.heard = side_.receive_state(r, now_s) || result.heard;
    if (const double age = now_s - r.send_time_s; std::isfinite(age)) {
      totals_.peer_delay_sum_s += age;
      ++totals_.peer_delay_samples;
      totals_.peer_delay_max_s = std::max(totals_.peer_delay_max_s, age);
    }
  }
  while (link_->poll_energy(energy_message_)) {
    ++totals_.peer_energy_received;
    // Credited once per sequence number, whatever the state: the quantum has left the peer's tank.
    (void)side_.receive_energy(from_message(energy_message_));
  }
  if (running) totals_.peer_longest_silence_ns = std::max(totals_.peer_longest_silence_ns, now - last_heard_ns_);
  if (result.heard) last_heard_ns_ = now;
  if (const std::uint64_t refused = link_->refused(); refused != refused_seen_) {
    refused_seen_ = refused;
    result.refused = true;
  }
  result.silence_ns = now - last_heard_ns_;
  return result;
}

}  // namespace teleop::daemon
