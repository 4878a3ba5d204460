#include <time.h>

#include <cstdio>

#include "teleop/drivers/canopen/sdo_client.hpp"

namespace teleop::drivers::canopen {

SdoClient::SdoClient(NodeId server, const CobIds& ids, std::int64_t timeout_ns) noexcept
    : server_(server), ids_(ids), timeout_ns_(timeout_ns) {}

std::optional<CanFrame> SdoClient::start_download(std::uint16_t index, std::uint8_t subindex,
                                                  std::uint32_t value, std::uint8_t size,
                                                  std::int64_t now_ns) noexcept {
  if (busy()) return std::nullopt;
  const SdoMessage request{SdoKind::download_request, server_, index, subindex, value, size, 0};
  const CanFrame frame = encode_sdo(request, /*to_server=*/true, ids_);
  result_ = SdoResult{};
  result_.status = SdoStatus::in_progress;
  result_.kind = SdoTransferKind::download;
  result_.index = index;
  result_.subindex = subindex;
  result_.size = size > 4 ? 4 : size;
  // Record what actually went on the wire (truncated to size).
  result_.value = frame.data[4] | (frame.data[5] << 8U) | (frame.data[6] << 16U) |
                  (static_cast<std::uint32_t>(frame.data[7]) << 24U);
  deadline_ns_ = now_ns + timeout_ns_;
  return frame;
}

std::optional<CanFrame> SdoClient::start_upload(std::uint16_t index, std::uint8_t subindex,
                                                std::int64_t now_ns) noexcept {
  if (busy()) return std::nullopt;
  result_ = SdoResult{};
  result_.status = SdoStatus::in_progress;
  result_.kind = SdoTransferKind::upload;
  result_.index = index;
  result_.subindex = subindex;
  deadline_ns_ = now_ns + timeout_ns_;
  return encode_sdo({SdoKind::upload_request, server_, index, subindex, 0, 0, 0}, true, ids_);
}

SdoFeed SdoClient::on_frame(const CanFrame& frame) noexcept {
  const auto decoded = decode_sdo(frame, ids_);
  if (!decoded) {
    const bool on_our_channel =
        !frame.extended && !frame.error &&
        frame.id == static_cast<std::uint32_t>(ids_.sdo_response_base) + server_;
    if (!on_our_channel) return SdoFeed::not_for_us;
    ++counters_.malformed_responses;
    return SdoFeed::ignored;
  }
  if (decoded->to_server) return SdoFeed::not_for_us;  // a request (ours echoed, or another client)
  const SdoMessage& msg = decoded->message;
  if (msg.node != server_) {
    ++counters_.other_node_responses;
    return SdoFeed::not_for_us;
  }
  const bool matches_object =
      busy() && msg.index == result_.index && msg.subindex == result_.subindex;
  if (!matches_object) {
    ++counters_.unexpected_responses;
    return SdoFeed::ignored;
  }
  switch (msg.kind) {
    case SdoKind::abort:
      ++counters_.aborts_received;
      result_.status = SdoStatus::aborted;
      result_.abort_code = msg.abort_code;
      return SdoFeed::completed;
    case SdoKind::download_response:
      if (result_.kind != SdoTransferKind::download) break;
      result_.status = SdoStatus::done;
      return SdoFeed::completed;
    case SdoKind::upload_response:
      if (result_.kind != SdoTransferKind::upload) break;
      result_.status = SdoStatus::done;
      result_.value = msg.value;
      result_.size = msg.size;
      return SdoFeed::completed;
    case SdoKind::download_request:
    case SdoKind::upload_request:
      break;  // not reachable on the response channel
  }
  ++counters_.unexpected_responses;
  return SdoFeed::ignored;
}

std::optional<CanFrame> SdoClient::poll(std::int64_t now_ns) noexcept {
  if (!busy() || now_ns < deadline_ns_) return std::nullopt;
  ++counters_.timeouts;
  return cancel();
}

std::optional<CanFrame> SdoClient::cancel() noexcept {
  if (!busy()) return std::nullopt;
  result_.status = SdoStatus::timed_out;
  result_.abort_code = sdo_abort::timeout;
  const SdoMessage abort{SdoKind::abort,    server_, result_.index, result_.subindex, 0, 0,
                         sdo_abort::timeout};
  return encode_sdo(abort, /*to_server=*/true, ids_);
}

std::string describe(const SdoResult& result, std::int64_t timeout_ns) {
  char object[64];
  if (result.kind == SdoTransferKind::download) {
    std::snprintf(object, sizeof object, "SDO write 0x%04X:%02X = %u", unsigned{result.index},
                  unsigned{result.subindex}, result.value);
  } else {
    std::snprintf(object, sizeof object, "SDO read 0x%04X:%02X", unsigned{result.index},
                  unsigned{result.subindex});
  }
  std::string text = object;
  char detail[64];
  switch (result.status) {
    case SdoStatus::idle:
      return text + " not started";
    case SdoStatus::in_progress:
      return text + " in progress";
    case SdoStatus::done:
      if (result.kind == SdoTransferKind::upload) {
        std::snprintf(detail, sizeof detail, " = %u (0x%X)", result.value, result.value);
        return text + detail;
      }
      return text + " done";
    case SdoStatus::aborted:
      std::snprintf(detail, sizeof detail, " refused: abort 0x%08X ", result.abort_code);
      return text + detail + std::string(result.abort_text());
    case SdoStatus::timed_out:
      if (timeout_ns > 0) {
        std::snprintf(detail, sizeof detail, " timed out: no response within %lld ms",
                      static_cast<long long>(timeout_ns / 1'000'000));
        return text + detail;
      }
      return text + " timed out: no response";
  }
  return text;
}

std::int64_t monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace teleop::drivers::canopen
