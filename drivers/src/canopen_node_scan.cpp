#include "teleop/drivers/canopen/node_scan.hpp"

#include <algorithm>
#include <limits>

#include "teleop/drivers/canopen/objects.hpp"

namespace teleop::drivers::canopen {
namespace {

struct Read {
  std::uint16_t index;
  std::uint8_t subindex;
};
// In order; the first answers whether the node is there.
constexpr Read kReads[] = {
    {object::device_type, 0},
    {object::identity, sub::identity_vendor},
    {object::identity, sub::identity_product},
    {object::identity, sub::identity_revision},
    {object::identity, sub::identity_serial},
    {object::device_name, 0},
    {object::supported_drive_modes, 0},
    {object::producer_heartbeat_time, 0},
};
constexpr std::size_t kReadCount = sizeof kReads / sizeof kReads[0];
constexpr std::size_t kVendorStep = 1;
constexpr std::size_t kNameStep = 5;

}  // namespace

NodeScan::Node::Node(NodeId node, const NodeScanOptions& options)
    : id(node), client(node, options.cob_ids, options.sdo_timeout_ns) {
  report.node = node;
}

NodeScan::NodeScan(const NodeScanOptions& options) : options_(options) {
  if (options_.first < 1) options_.first = 1;
  if (options_.last > 127) options_.last = 127;
  if (options_.max_in_flight == 0) options_.max_in_flight = 1;
  for (int n = options_.first; n <= options_.last; ++n) nodes_.emplace_back(static_cast<NodeId>(n), options_);
}

ScannedObject& NodeScan::slot(Node& node, std::size_t step) {
  NodeReport& r = node.report;
  switch (step) {
    case 0: return r.device_type;
    case 1: case 2: case 3: case 4: return r.identity[step - 1];
    case kNameStep: return r.name;
    case 6: return r.supported_modes;
    default: return r.heartbeat_time;
  }
}

void NodeScan::start(std::int64_t now_ns) {
  started_ = true;
  admit(now_ns);
}

void NodeScan::admit(std::int64_t now_ns) {
  while (in_flight_ < options_.max_in_flight && next_to_admit_ < nodes_.size()) {
    Node& node = nodes_[next_to_admit_++];
    if (node.phase != Phase::waiting) continue;
    ++in_flight_;
    node.step = 0;
    begin_read(node, now_ns);
  }
}

void NodeScan::begin_read(Node& node, std::int64_t now_ns) {
  node.phase = Phase::reading;
  const Read& read = kReads[node.step];
  if (const auto frame = node.client.start_upload(read.index, read.subindex, now_ns)) outbox_.push_back(*frame);
  node.wait_until_ns = now_ns + options_.sdo_timeout_ns;
}

void NodeScan::finish_read(Node& node, std::int64_t now_ns) {
  // The client's own abort (a timeout, a toggle error) goes out, except to a node that never
  // answered: nobody is there to hear it.
  const auto abort = node.client.poll(now_ns);
  const SdoResult& result = node.client.result();
  if (abort && !(node.step == 0 && result.status == SdoStatus::timed_out)) outbox_.push_back(*abort);
  ScannedObject& object = slot(node, node.step);
  object.result = result;
  if (node.step == kNameStep && result.ok()) object.text = std::string(node.client.text());
  if (node.step == 0) node.report.answered_sdo = result.status != SdoStatus::timed_out;
  ++node.step;
  if (!node.report.answered_sdo) node.step = kReadCount;  // nobody there
  if (node.step == kVendorStep + 1 && !result.ok()) node.step = kNameStep;  // no 0x1018: skip 2-4
  if (node.step < kReadCount) {
    begin_read(node, now_ns);
    return;
  }
  --in_flight_;
  const ScannedObject& hb = node.report.heartbeat_time;
  if (node.report.heartbeats == 0 && hb.ok() && (hb.result.value & 0xFFFFU) != 0) {
    // It says it heartbeats: wait for one, to learn its NMT state.
    const std::int64_t period_ns = std::int64_t{hb.result.value & 0xFFFFU} * 1'000'000;
    node.wait_until_ns = now_ns + std::min(period_ns + period_ns / 2, options_.heartbeat_wait_max_ns);
    node.phase = Phase::heartbeat_wait;
  } else {
    node.phase = Phase::finished;
  }
  admit(now_ns);
}

void NodeScan::on_frame(const CanFrame& frame, std::int64_t now_ns) {
  if (frame.error || frame.extended) return;
  if (const auto hb = decode_heartbeat(frame, options_.cob_ids)) {
    if (hb->node < options_.first || hb->node > options_.last) return;
    Node& node = nodes_[hb->node - options_.first];
    ++node.report.heartbeats;
    // A boot-up is followed by pre-operational without a message (CiA 301).
    node.report.boot_up_heard = node.report.boot_up_heard || hb->state == NmtState::boot_up;
    node.report.nmt_state = hb->state == NmtState::boot_up ? NmtState::pre_operational : hb->state;
    if (node.phase == Phase::heartbeat_wait) node.phase = Phase::finished;
    return;
  }
  const auto sdo = decode_sdo(frame, options_.cob_ids);
  if (!sdo || sdo->to_server) return;
  const NodeId id = sdo->message.node;
  if (id < options_.first || id > options_.last) return;
  Node& node = nodes_[id - options_.first];
  if (node.phase != Phase::reading) return;
  switch (node.client.on_frame(frame)) {
    case SdoFeed::completed:
      finish_read(node, now_ns);
      break;
    case SdoFeed::progressed:
      if (const auto next = node.client.poll(now_ns)) outbox_.push_back(*next);
      node.wait_until_ns = now_ns + options_.sdo_timeout_ns;
      break;
    default:
      break;
  }
}

void NodeScan::poll(std::int64_t now_ns) {
  for (Node& node : nodes_) {
    if (node.phase == Phase::reading && now_ns >= node.wait_until_ns) {
      // The client decides: its deadline restarts with each step of a segmented transfer.
      if (node.client.busy()) {
        const auto frame = node.client.poll(now_ns);
        if (node.client.busy()) {
          if (frame) outbox_.push_back(*frame);
          node.wait_until_ns = now_ns + options_.sdo_timeout_ns;
          continue;
        }
        // Timed out: poll() returned its abort; finish_read() decides whether to send it.
        if (frame && !(node.step == 0)) outbox_.push_back(*frame);
        node.report.answered_sdo = node.report.answered_sdo || node.step > 0;
      }
      finish_read(node, now_ns);
    } else if (node.phase == Phase::heartbeat_wait && now_ns >= node.wait_until_ns) {
      node.phase = Phase::finished;
    }
  }
}

std::optional<CanFrame> NodeScan::take_frame() {
  if (outbox_.empty()) return std::nullopt;
  const CanFrame frame = outbox_.front();
  outbox_.pop_front();
  return frame;
}

bool NodeScan::done() const noexcept {
  if (!started_ || next_to_admit_ < nodes_.size() || in_flight_ != 0 || !outbox_.empty()) return false;
  return std::none_of(nodes_.begin(), nodes_.end(), [](const Node& n) { return n.phase == Phase::heartbeat_wait; });
}

std::int64_t NodeScan::next_deadline_ns() const noexcept {
  std::int64_t next = std::numeric_limits<std::int64_t>::max();
  for (const Node& node : nodes_) {
    if (node.phase == Phase::reading || node.phase == Phase::heartbeat_wait) next = std::min(next, node.wait_until_ns);
  }
  return next;
}

std::vector<NodeReport> NodeScan::reports() const {
  std::vector<NodeReport> out;
  for (const Node& node : nodes_) {
    if (node.report.answered_sdo || node.report.heartbeats > 0) out.push_back(node.report);
  }
  return out;
}

}  // namespace teleop::drivers::canopen
