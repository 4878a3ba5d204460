#include "teleop/control/energy_exchange.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

void ExchangeSettings::validate(const std::string& where) const {
  if (!(send_fraction >= 0.0 && send_fraction <= 1.0)) {
    throw ParameterError(where + ".send_fraction = " + std::to_string(send_fraction) + ": expected in [0, 1]");
  }
}

EnergySender::EnergySender(const ExchangeSettings& settings)
    : settings_(settings), next_sequence_(settings.first_sequence) {
  settings.validate("exchange");
}

double EnergySender::peer_estimate(const PeerReport& report) const noexcept {
  if (!report.heard) return 0.0;
  // An acknowledgement of records not sent yet is wrong: the report alone, nothing in flight.
  if (report.acknowledged > next_sequence_) return report.tank_J;
  const std::uint64_t first = settings_.first_sequence;
  const std::uint64_t oldest = std::max(first, next_sequence_ - first > kHistory ? next_sequence_ - kHistory : first);
  double arrived = 0.0;  // sent_total_ when the last acknowledged record left
  if (report.acknowledged > oldest) {
    arrived = sent_through_[(report.acknowledged - 1) % kHistory];
  } else if (oldest > first) {
    arrived = sent_through_[oldest % kHistory];  // older than remembered: the history in flight
  }
  return report.tank_J + std::max(0.0, sent_total_ - arrived);
}

EnergyRecord EnergySender::send(PassivityLayer& tank, const EnergyReceiver& peer) noexcept {
  const PeerReport& report = peer.report();
  const double downhill = tank.energy().tank - peer_estimate(report);
  const double asked = report.heard && downhill > 0.0 ? 0.5 * settings_.send_fraction * downhill : 0.0;
  const double quantum = tank.take_to_send(asked);
  sent_total_ += quantum;
  sent_through_[next_sequence_ % kHistory] = sent_total_;
  return EnergyRecord{.sequence = next_sequence_++,
                      .quantum_J = quantum,
                      .sender_tank_J = tank.energy().tank,
                      .acknowledged = peer.acknowledged()};
}

bool EnergyReceiver::admit(std::uint64_t sequence) noexcept {
  if (!seen_any_ || sequence > highest_) {
    const std::uint64_t shift = seen_any_ ? sequence - highest_ : kWindow;
    mask_ = shift >= kWindow ? 0 : mask_ << shift;
    mask_ |= 1;
    highest_ = sequence;
    seen_any_ = true;
    return true;
  }
  const std::uint64_t age = highest_ - sequence;
  if (age >= kWindow) {
    ++counts_.too_old;
    return false;
  }
  const std::uint64_t bit = std::uint64_t{1} << age;
  if ((mask_ & bit) != 0) {
    ++counts_.duplicates;
    return false;
  }
  mask_ |= bit;
  return true;
}

double EnergyReceiver::receive(const EnergyRecord& record, PassivityLayer& tank) noexcept {
  if (!admit(record.sequence)) return 0.0;
  // The newest record is the peer's latest report; an older one inside the window is credited
  // but says less than what was heard already.
  if (record.sequence == highest_ && std::isfinite(record.sender_tank_J) && record.sender_tank_J >= 0.0) {
    report_ = PeerReport{.heard = true,
                         .sequence = record.sequence,
                         .tank_J = record.sender_tank_J,
                         .acknowledged = record.acknowledged};
  }
  if (!(record.quantum_J >= 0.0) || !std::isfinite(record.quantum_J)) {
    ++counts_.invalid;
    return 0.0;
  }
  ++counts_.credited;
  return tank.credit_received(record.quantum_J);
}

}  // namespace teleop::control
