// The master–slave link on Cyclone DDS (dds_link.hpp). Everything that touches DDS runs on the
// network thread, or in the constructor and destructor; the real-time side only touches the rings
// and atomics.
#include "teleop/drivers/dds_link.hpp"

#include <dds/dds.h>
#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <mutex>
#include <thread>

#include "Energy.h"
#include "JointState.h"
#include "teleop/drivers/spsc_ring.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

using JointState = sensor_msgs_msg_dds__JointState_;
using Energy = teleopd_msg_dds__Energy_;

std::int64_t now_ns(clockid_t clock) noexcept {
  timespec t{};
  clock_gettime(clock, &t);
  return std::int64_t{t.tv_sec} * 1'000'000'000 + t.tv_nsec;
}

builtin_interfaces_msg_dds__Time_ to_time(std::int64_t ns) noexcept {
  const std::int64_t sec = ns / 1'000'000'000;
  return {static_cast<std::int32_t>(sec), static_cast<std::uint32_t>(ns - sec * 1'000'000'000)};
}

std::int64_t from_time(const builtin_interfaces_msg_dds__Time_& t) noexcept {
  return std::int64_t{t.sec} * 1'000'000'000 + t.nanosec;
}

[[noreturn]] void fail(const std::string& what, dds_return_t rc) {
  throw Error(ErrorKind::system, "DDS link: " + what + ": " + dds_strretcode(rc));
}

dds_entity_t checked(dds_entity_t entity, const std::string& what) {
  if (entity < 0) fail(what, entity);
  return entity;
}

struct QosDeleter {
  void operator()(dds_qos_t* q) const noexcept { dds_delete_qos(q); }
};
using Qos = std::unique_ptr<dds_qos_t, QosDeleter>;

Qos endpoint_qos(const TopicQos& q) {
  Qos qos(dds_create_qos());
  // Writes happen on the network thread; a reliable writer with keep-last history does not wait
  // for acknowledgements, the blocking time only bounds a resource limit.
  dds_qset_reliability(qos.get(), q.reliability == Reliability::reliable ? DDS_RELIABILITY_RELIABLE
                                                                         : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_MSECS(1));
  dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, static_cast<std::int32_t>(q.depth));
  dds_qset_durability(qos.get(), DDS_DURABILITY_VOLATILE);
  return qos;
}

Qos partition_qos(const std::string& partition) {
  Qos qos(dds_create_qos());
  if (!partition.empty()) dds_qset_partition1(qos.get(), partition.c_str());
  return qos;
}

std::string hex64(std::uint64_t v) {
  char text[24];
  std::snprintf(text, sizeof text, "0x%016" PRIx64, v);
  return text;
}

}  // namespace

std::string state_frame_id(std::uint64_t sequence, std::uint64_t config_hash, std::uint32_t protocol) {
  char text[80];
  std::snprintf(text, sizeof text, "teleopd;seq=%" PRIu64 ";hash=%016" PRIx64 ";proto=%" PRIu32, sequence, config_hash,
                protocol);
  return text;
}

bool parse_state_frame_id(const char* frame_id, std::uint64_t& sequence, std::uint64_t& config_hash,
                          std::uint32_t& protocol) noexcept {
  if (frame_id == nullptr || std::strncmp(frame_id, "teleopd;seq=", 12) != 0) return false;
  const char* p = frame_id + 12;
  char* end = nullptr;
  if (*p < '0' || *p > '9') return false;
  const unsigned long long seq = std::strtoull(p, &end, 10);
  if (std::strncmp(end, ";hash=", 6) != 0) return false;
  p = end + 6;
  if (std::strlen(p) < 16) return false;
  for (int i = 0; i < 16; ++i) {
    if (std::isxdigit(static_cast<unsigned char>(p[i])) == 0) return false;
  }
  const unsigned long long hash = std::strtoull(p, &end, 16);
  if (end != p + 16 || std::strncmp(end, ";proto=", 7) != 0) return false;
  p = end + 7;
  if (*p < '0' || *p > '9') return false;
  const unsigned long proto = std::strtoul(p, &end, 10);
  if (*end != '\0' || proto > UINT32_MAX) return false;
  sequence = seq;
  config_hash = hash;
  protocol = static_cast<std::uint32_t>(proto);
  return true;
}

struct DdsLink::Impl {
  static constexpr std::size_t kStateRing = 16;    // only the newest state matters
  static constexpr std::size_t kEnergyRing = 256;  // records are never merged: room for 1/4 s at 1 kHz
  static constexpr std::uint32_t kTakeBatch = 16;

  DdsLinkSettings settings;
  std::string own_state, own_energy, peer_state, peer_energy;  // topic names
  SpscRing<StateMessage, kStateRing> out_state, in_state;
  SpscRing<EnergyMessage, kEnergyRing> out_energy, in_energy;

  std::atomic<std::int64_t> last_receive{0};
  std::atomic<std::uint64_t> sent_state{0}, sent_energy{0}, received_state{0}, received_energy{0};
  std::atomic<std::uint64_t> refused{0}, write_errors{0};
  std::atomic<int> matched{0};
  std::atomic<bool> stop{false};
  mutable std::mutex reason_mutex;
  std::string reason;

  // The state's joint names ("master_joint_0", ...), pointed at by every JointState written.
  std::array<std::string, kMaxLinkJoints> names;
  std::array<char*, kMaxLinkJoints> name_pointers{};

  // Deletes the participant and every entity under it, also when the constructor throws half-way
  // (the destructor of Impl would not run then). Declared before the thread: destroyed after it.
  struct Participant {
    dds_entity_t id = 0;
    Participant() = default;
    Participant(const Participant&) = delete;
    Participant& operator=(const Participant&) = delete;
    ~Participant() {
      if (id > 0) dds_delete(id);
    }
  } owner;
  dds_entity_t participant = 0, state_writer = 0, energy_writer = 0, state_reader = 0, energy_reader = 0;
  dds_entity_t waitset = 0, wake = 0;
  std::thread thread;

  explicit Impl(const DdsLinkSettings& s) : settings(s) {
    validate(s.network);
    if (s.send_poll_ns < 10'000 || s.send_poll_ns > 100'000'000) {
      throw Error(ErrorKind::parameter, "DDS link: send_poll_ns " + std::to_string(s.send_poll_ns) +
                                            ", expected [10 µs, 100 ms]");
    }
    const LinkRole peer = peer_of(s.role);
    own_state = state_topic(s.network, s.role);
    own_energy = energy_topic(s.network, s.role);
    peer_state = state_topic(s.network, peer);
    peer_energy = energy_topic(s.network, peer);
    for (int j = 0; j < kMaxLinkJoints; ++j) {
      const auto i = static_cast<std::size_t>(j);
      names[i] = std::string(to_string(s.role)) + "_joint_" + std::to_string(j);
      name_pointers[i] = names[i].data();
    }

    const std::string domain = "domain " + std::to_string(s.network.domain_id);
    participant = checked(dds_create_participant(s.network.domain_id, nullptr, nullptr), "participant on " + domain);
    owner.id = participant;
    const Qos groups = partition_qos(s.network.partition);
    const dds_entity_t publisher = checked(dds_create_publisher(participant, groups.get(), nullptr), "publisher");
    const dds_entity_t subscriber = checked(dds_create_subscriber(participant, groups.get(), nullptr), "subscriber");
    const auto topic = [&](const dds_topic_descriptor_t* type, const std::string& name) {
      return checked(dds_create_topic(participant, type, name.c_str(), nullptr, nullptr), "topic " + name);
    };
    const Qos state_qos = endpoint_qos(s.network.state);
    const Qos energy_qos = endpoint_qos(s.network.energy);
    state_writer = checked(dds_create_writer(publisher, topic(&sensor_msgs_msg_dds__JointState__desc, own_state),
                                             state_qos.get(), nullptr), "writer " + own_state);
    energy_writer = checked(dds_create_writer(publisher, topic(&teleopd_msg_dds__Energy__desc, own_energy),
                                              energy_qos.get(), nullptr), "writer " + own_energy);
    state_reader = checked(dds_create_reader(subscriber, topic(&sensor_msgs_msg_dds__JointState__desc, peer_state),
                                             state_qos.get(), nullptr), "reader " + peer_state);
    energy_reader = checked(dds_create_reader(subscriber, topic(&teleopd_msg_dds__Energy__desc, peer_energy),
                                              energy_qos.get(), nullptr), "reader " + peer_energy);

    waitset = checked(dds_create_waitset(participant), "waitset");
    wake = checked(dds_create_guardcondition(participant), "guard condition");
    for (const dds_entity_t reader : {state_reader, energy_reader}) {
      const dds_entity_t data = checked(dds_create_readcondition(reader, DDS_ANY_STATE), "read condition");
      if (const dds_return_t rc = dds_waitset_attach(waitset, data, data); rc < 0) fail("waitset attach", rc);
    }
    if (const dds_return_t rc = dds_waitset_attach(waitset, wake, wake); rc < 0) fail("waitset attach", rc);
    thread = std::thread([this] { run(); });
    pthread_setname_np(thread.native_handle(), "teleopd-dds");
  }

  ~Impl() {
    stop.store(true, std::memory_order_release);
    if (wake > 0) dds_set_guardcondition(wake, true);
    if (thread.joinable()) thread.join();  // then `owner` deletes the DDS entities
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void run() noexcept {
    std::array<dds_attach_t, 3> fired{};
    while (!stop.load(std::memory_order_acquire)) {
      send_queued();
      (void)dds_waitset_wait(waitset, fired.data(), fired.size(), settings.send_poll_ns);
      take_state();
      take_energy();
      dds_subscription_matched_status_t a{}, b{};
      if (dds_get_subscription_matched_status(state_reader, &a) == DDS_RETCODE_OK &&
          dds_get_subscription_matched_status(energy_reader, &b) == DDS_RETCODE_OK) {
        matched.store(static_cast<int>(a.current_count + b.current_count), std::memory_order_relaxed);
      }
    }
  }

  void send_queued() noexcept {
    StateMessage m;
    while (out_state.try_pop(m)) {
      const std::int64_t stamp = m.send_time_ns != 0 ? m.send_time_ns : now_ns(CLOCK_REALTIME);
      const std::string frame = state_frame_id(m.sequence, settings.config_hash, settings.protocol);
      const auto n = static_cast<std::uint32_t>(std::min<int>(m.joints, kMaxLinkJoints));  // the arrays' size
      JointState js{};
      js.header.stamp = to_time(stamp);
      js.header.frame_id = const_cast<char*>(frame.c_str());  // NOLINT: DDS only reads it
      js.name = {n, n, name_pointers.data(), false};
      js.position = {n, n, m.position.data(), false};
      js.velocity = {n, n, m.velocity.data(), false};
      js.effort = {n, n, m.effort.data(), false};
      count_write(dds_write(state_writer, &js), sent_state);
    }
    EnergyMessage e;
    while (out_energy.try_pop(e)) {
      Energy rec{};
      rec.stamp = to_time(e.send_time_ns != 0 ? e.send_time_ns : now_ns(CLOCK_REALTIME));
      rec.sequence_number = e.sequence;
      rec.quantum_j = e.quantum_J;
      rec.sender_tank_j = e.sender_tank_J;
      rec.acknowledged = e.acknowledged;
      rec.config_hash = settings.config_hash;
      rec.protocol = settings.protocol;
      count_write(dds_write(energy_writer, &rec), sent_energy);
    }
  }

  void count_write(dds_return_t rc, std::atomic<std::uint64_t>& sent) noexcept {
    (rc == DDS_RETCODE_OK ? sent : write_errors).fetch_add(1, std::memory_order_relaxed);
  }

  // A peer's record that says who sent it; refused (with the reason kept) unless it is ours.
  bool admit(const std::string& topic, std::uint64_t hash, std::uint32_t protocol) {
    if (protocol != settings.protocol) {
      refuse(topic, "its protocol version is " + std::to_string(protocol) + ", ours " +
                        std::to_string(settings.protocol) + " (the two teleopd versions differ)");
      return false;
    }
    if (hash != settings.config_hash) {
      refuse(topic, "its config hash is " + hex64(hash) + ", ours " + hex64(settings.config_hash) +
                        " (the two sides' configurations differ)");
      return false;
    }
    return true;
  }

  void refuse(const std::string& topic, const std::string& why) {
    refused.fetch_add(1, std::memory_order_relaxed);
    const std::lock_guard lock(reason_mutex);
    reason = std::string("refused a record of the ") + to_string(peer_of(settings.role)) + " on " + topic + ": " + why;
  }

  void alive() noexcept { last_receive.store(now_ns(CLOCK_MONOTONIC), std::memory_order_release); }

  template <typename Sample, typename Handle>
  void take(dds_entity_t reader, Handle handle) {
    std::array<void*, kTakeBatch> samples{};
    std::array<dds_sample_info_t, kTakeBatch> infos{};
    for (;;) {
      samples[0] = nullptr;  // loaned samples
      const dds_return_t n = dds_take(reader, samples.data(), infos.data(), kTakeBatch, kTakeBatch);
      if (n <= 0) return;
      for (dds_return_t i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        if (infos[k].valid_data) handle(*static_cast<const Sample*>(samples[k]));
      }
      dds_return_loan(reader, samples.data(), n);
      if (static_cast<std::uint32_t>(n) < kTakeBatch) return;
    }
  }

  void take_state() {
    take<JointState>(state_reader, [this](const JointState& js) {
      std::uint64_t seq = 0, hash = 0;
      std::uint32_t protocol = 0;
      if (!parse_state_frame_id(js.header.frame_id, seq, hash, protocol)) {
        const std::string frame = js.header.frame_id != nullptr ? js.header.frame_id : "";
        refuse(peer_state, "its header.frame_id '" + frame.substr(0, 60) +
                               "' is not teleopd's (expected teleopd;seq=N;hash=H;proto=P)");
        return;
      }
      if (!admit(peer_state, hash, protocol)) return;
      const std::uint32_t n = js.position._length;
      if (n > static_cast<std::uint32_t>(kMaxLinkJoints) || js.velocity._length != n || js.effort._length != n) {
        refuse(peer_state, "position, velocity and effort have " + std::to_string(n) + ", " +
                               std::to_string(js.velocity._length) + " and " + std::to_string(js.effort._length) +
                               " entries, expected the same number, at most " + std::to_string(kMaxLinkJoints));
        return;
      }
      StateMessage m;
      m.sequence = seq;
      m.send_time_ns = from_time(js.header.stamp);
      m.receive_time_ns = now_ns(CLOCK_REALTIME);
      m.joints = static_cast<std::uint8_t>(n);
      for (std::uint32_t j = 0; j < n; ++j) {
        m.position[j] = js.position._buffer[j];
        m.velocity[j] = js.velocity._buffer[j];
        m.effort[j] = js.effort._buffer[j];
      }
      alive();
      received_state.fetch_add(1, std::memory_order_relaxed);
      (void)in_state.try_push(m);  // a full ring counts the drop
    });
  }

  void take_energy() {
    take<Energy>(energy_reader, [this](const Energy& rec) {
      if (!admit(peer_energy, rec.config_hash, rec.protocol)) return;
      // A quantum the receiver credits must be energy the sender can have given away.
      if (!std::isfinite(rec.quantum_j) || rec.quantum_j < 0.0) {
        refuse(peer_energy, "its quantum_j is " + std::to_string(rec.quantum_j) + " J, expected a finite value >= 0");
        return;
      }
      EnergyMessage e;
      e.sequence = rec.sequence_number;
      e.quantum_J = rec.quantum_j;
      e.sender_tank_J = rec.sender_tank_j;  // a hint: the policy ignores one not finite or < 0
      e.acknowledged = rec.acknowledged;
      e.send_time_ns = from_time(rec.stamp);
      e.receive_time_ns = now_ns(CLOCK_REALTIME);
      alive();
      received_energy.fetch_add(1, std::memory_order_relaxed);
      (void)in_energy.try_push(e);
    });
  }
};

DdsLink::DdsLink(const DdsLinkSettings& settings) : impl_(std::make_unique<Impl>(settings)) {}
DdsLink::~DdsLink() = default;

bool DdsLink::try_push_state(const StateMessage& message) noexcept { return impl_->out_state.try_push(message); }
bool DdsLink::try_push_energy(const EnergyMessage& message) noexcept { return impl_->out_energy.try_push(message); }
bool DdsLink::poll_state(StateMessage& out) noexcept { return impl_->in_state.try_pop(out); }
bool DdsLink::poll_energy(EnergyMessage& out) noexcept { return impl_->in_energy.try_pop(out); }
std::int64_t DdsLink::last_receive_ns() const noexcept { return impl_->last_receive.load(std::memory_order_acquire); }
std::uint64_t DdsLink::refused() const noexcept { return impl_->refused.load(std::memory_order_relaxed); }
int DdsLink::matched_peer_writers() const noexcept { return impl_->matched.load(std::memory_order_relaxed); }
const DdsLinkSettings& DdsLink::settings() const noexcept { return impl_->settings; }

DdsLinkCounters DdsLink::counters() const noexcept {
  const Impl& i = *impl_;
  constexpr auto r = std::memory_order_relaxed;
  return {.sent_state = i.sent_state.load(r),
          .sent_energy = i.sent_energy.load(r),
          .received_state = i.received_state.load(r),
          .received_energy = i.received_energy.load(r),
          .dropped_outgoing_state = i.out_state.dropped(),
          .dropped_outgoing_energy = i.out_energy.dropped(),
          .dropped_incoming_state = i.in_state.dropped(),
          .dropped_incoming_energy = i.in_energy.dropped(),
          .refused = i.refused.load(r),
          .write_errors = i.write_errors.load(r)};
}

std::string DdsLink::last_refusal() const {
  const std::lock_guard lock(impl_->reason_mutex);
  return impl_->reason;
}

}  // namespace teleop::drivers
