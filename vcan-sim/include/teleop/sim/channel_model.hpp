#pragma once
// A seeded model of one direction of a network link, for the offline two-PC experiment
// (teleop-sim delay): each packet is lost with probability `loss`, or arrives after the constant
// delay plus a jitter drawn uniformly from ±jitter × delay. Jitter wider than the send period
// reorders packets, as a real network does; `duplicate` delivers a second copy (its own delay),
// for the receivers' dedupe. Not real-time (a heap of packets in flight); deterministic per seed.
#include <cstdint>
#include <queue>
#include <random>
#include <string>
#include <vector>

namespace teleop::sim {

struct ChannelSettings {
  double delay_s = 0.0;    // one way, >= 0
  double jitter = 0.0;     // fraction of the delay, in [0, 1]
  double loss = 0.0;       // probability, in [0, 1]
  double duplicate = 0.0;  // probability that a delivered packet comes twice, in [0, 1]
  void validate(const std::string& where) const;  // throws control::ParameterError
};

template <typename Record>
class Channel {
 public:
  Channel(const ChannelSettings& settings, std::uint64_t seed) : settings_(settings), rng_(seed) {
    settings.validate("channel");
  }

  void send(const Record& record, double now_s) {
    if (uniform_(rng_) < settings_.loss) {
      ++lost_;
      return;
    }
    enqueue(record, now_s);
    if (settings_.duplicate > 0.0 && uniform_(rng_) < settings_.duplicate) enqueue(record, now_s);
  }

  // Calls deliver(record) for every packet that has arrived by now_s, in order of arrival (equal
  // arrival times: in the order sent).
  template <typename F>
  void deliver(double now_s, F&& deliver) {
    while (!in_flight_.empty() && in_flight_.top().arrival_s <= now_s) {
      const Packet p = in_flight_.top();
      in_flight_.pop();
      if (p.order < last_order_) ++reordered_;
      last_order_ = p.order;
      deliver(p.record);
    }
  }

  [[nodiscard]] long lost() const noexcept { return lost_; }
  [[nodiscard]] long reordered() const noexcept { return reordered_; }  // delivered after a later one
  [[nodiscard]] std::size_t in_flight() const noexcept { return in_flight_.size(); }

 private:
  struct Packet {
    double arrival_s;
    std::uint64_t order;
    Record record;
  };
  struct Later {
    bool operator()(const Packet& a, const Packet& b) const noexcept {
      return a.arrival_s != b.arrival_s ? a.arrival_s > b.arrival_s : a.order > b.order;
    }
  };

  void enqueue(const Record& record, double now_s) {
    const double spread = settings_.jitter * settings_.delay_s;
    const double delay = settings_.delay_s + spread * (2.0 * uniform_(rng_) - 1.0);
    in_flight_.push(Packet{.arrival_s = now_s + delay, .order = next_order_++, .record = record});
  }

  ChannelSettings settings_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::priority_queue<Packet, std::vector<Packet>, Later> in_flight_;
  std::uint64_t next_order_ = 0, last_order_ = 0;
  long lost_ = 0, reordered_ = 0;
};

}  // namespace teleop::sim
