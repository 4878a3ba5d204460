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
  result_.length = result_.size == 0 ? 4U : result_.size;
  for (std::size_t i = 0; i < 4; ++i) buffer_[i] = frame.data[4 + i];
  in_segments_ = false;
  pending_.reset();
  deadline_ns_ = now_ns + timeout_ns_;
  return frame;
}

std::optional<CanFrame> SdoClient::start_download_data(std::uint16_t index, std::uint8_t subindex,
                                                       std::span<const std::uint8_t> data,
                                                       std::int64_t now_ns, bool segmented) noexcept {
  if (busy() || data.empty() || data.size() > kMaxData) return std::nullopt;
  if (data.size() <= 4 && !segmented) {
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < data.size(); ++i) value |= std::uint32_t{data[i]} << (8U * i);
    return start_download(index, subindex, value, static_cast<std::uint8_t>(data.size()), now_ns);
  }
  result_ = SdoResult{};
  result_.status = SdoStatus::in_progress;
  result_.kind = SdoTransferKind::download;
  result_.index = index;
  result_.subindex = subindex;
  result_.segmented = true;
  result_.length = static_cast<std::uint32_t>(data.size());
  for (std::size_t i = 0; i < data.size(); ++i) buffer_[i] = data[i];
  for (std::size_t i = 0; i < 4 && i < data.size(); ++i) result_.value |= std::uint32_t{data[i]} << (8U * i);
  in_segments_ = false;
  offset_ = 0;
  toggle_ = false;
  pending_.reset();
  deadline_ns_ = now_ns + timeout_ns_;
  const SdoMessage request{SdoKind::download_initiate, server_, index, subindex, result_.length, 4, 0};
  return encode_sdo(request, /*to_server=*/true, ids_);
}

std::optional<CanFrame> SdoClient::start_upload(std::uint16_t index, std::uint8_t subindex,
                                                std::int64_t now_ns) noexcept {
  if (busy()) return std::nullopt;
  result_ = SdoResult{};
  result_.status = SdoStatus::in_progress;
  result_.kind = SdoTransferKind::upload;
  result_.index = index;
  result_.subindex = subindex;
  in_segments_ = false;
  pending_.reset();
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
  if (msg.kind == SdoKind::upload_segment || msg.kind == SdoKind::download_segment_response) {
    return on_segment(msg);  // segments carry no index: they belong to the transfer in progress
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
      pending_.reset();
      return SdoFeed::completed;
    case SdoKind::download_response:
      if (result_.kind != SdoTransferKind::download || in_segments_) break;
      if (result_.segmented) {
        in_segments_ = true;
        queue_next_segment();
        return SdoFeed::progressed;
      }
      result_.status = SdoStatus::done;
      return SdoFeed::completed;
    case SdoKind::upload_response:
      if (result_.kind != SdoTransferKind::upload || in_segments_) break;
      result_.status = SdoStatus::done;
      result_.value = msg.value;
      result_.size = msg.size;
      result_.length = msg.size == 0 ? 4U : msg.size;
      for (std::size_t i = 0; i < 4; ++i) buffer_[i] = static_cast<std::uint8_t>(msg.value >> (8U * i));
      return SdoFeed::completed;
    case SdoKind::upload_initiate_response:
      if (result_.kind != SdoTransferKind::upload || in_segments_) break;
      result_.segmented = true;
      in_segments_ = true;
      expected_length_ = msg.size != 0 ? msg.value : 0;
      if (expected_length_ > kMaxData) {
        abort_transfer(sdo_abort::out_of_memory);
        return SdoFeed::completed;
      }
      toggle_ = false;
      pending_ = encode_sdo({SdoKind::upload_segment_request, server_}, /*to_server=*/true, ids_);
      return SdoFeed::progressed;
    default:
      break;  // requests and segments: not reachable here
  }
  ++counters_.unexpected_responses;
  return SdoFeed::ignored;
}

SdoFeed SdoClient::on_segment(const SdoMessage& msg) noexcept {
  const bool upload = msg.kind == SdoKind::upload_segment;
  const SdoTransferKind kind = upload ? SdoTransferKind::upload : SdoTransferKind::download;
  if (!busy() || !in_segments_ || result_.kind != kind || pending_) {
    ++counters_.unexpected_responses;  // no segmented transfer, or not its turn
    return SdoFeed::ignored;
  }
  if (msg.toggle != toggle_) {
    abort_transfer(sdo_abort::toggle_bit);
    return SdoFeed::completed;
  }
  if (!upload) {
    // The segment [offset_ - sent, offset_) is confirmed.
    if (offset_ >= result_.length) {
      result_.status = SdoStatus::done;
      return SdoFeed::completed;
    }
    toggle_ = !toggle_;
    queue_next_segment();
    return SdoFeed::progressed;
  }
  if (result_.length + msg.size > kMaxData) {
    abort_transfer(sdo_abort::out_of_memory);
    return SdoFeed::completed;
  }
  for (std::size_t i = 0; i < msg.size; ++i) buffer_[result_.length + i] = msg.data[i];
  result_.length += msg.size;
  if (!msg.last) {
    toggle_ = !toggle_;
    SdoMessage request{SdoKind::upload_segment_request, server_};
    request.toggle = toggle_;
    pending_ = encode_sdo(request, /*to_server=*/true, ids_);
    return SdoFeed::progressed;
  }
  if (expected_length_ != 0 && result_.length != expected_length_) {
    abort_transfer(sdo_abort::length_mismatch);
    return SdoFeed::completed;
  }
  result_.value = 0;
  for (std::size_t i = 0; i < 4 && i < result_.length; ++i) result_.value |= std::uint32_t{buffer_[i]} << (8U * i);
  result_.status = SdoStatus::done;
  return SdoFeed::completed;
}

void SdoClient::queue_next_segment() noexcept {
  SdoMessage segment{SdoKind::download_segment, server_};
  const std::uint32_t left = result_.length - offset_;
  segment.size = static_cast<std::uint8_t>(left < 7 ? left : 7);
  for (std::size_t i = 0; i < segment.size; ++i) segment.data[i] = buffer_[offset_ + i];
  offset_ += segment.size;
  segment.toggle = toggle_;
  segment.last = offset_ >= result_.length;
  pending_ = encode_sdo(segment, /*to_server=*/true, ids_);
}

void SdoClient::abort_transfer(std::uint32_t code) noexcept {
  result_.status = SdoStatus::aborted;
  result_.abort_code = code;
  const SdoMessage abort{SdoKind::abort, server_, result_.index, result_.subindex, 0, 0, code};
  pending_ = encode_sdo(abort, /*to_server=*/true, ids_);
}

std::string_view SdoClient::text() const noexcept {
  std::size_t n = 0;
  while (n < result_.length && buffer_[n] != 0) ++n;
  return {reinterpret_cast<const char*>(buffer_.data()), n};
}

std::optional<CanFrame> SdoClient::poll(std::int64_t now_ns) noexcept {
  if (pending_) {
    // Each step of a segmented transfer has the whole timeout for its answer.
    deadline_ns_ = now_ns + timeout_ns_;
    const CanFrame frame = *pending_;
    pending_.reset();
    return frame;
  }
  if (!busy() || now_ns < deadline_ns_) return std::nullopt;
  ++counters_.timeouts;
  return cancel();
}

std::optional<CanFrame> SdoClient::cancel() noexcept {
  if (!busy()) return std::nullopt;
  pending_.reset();
  result_.status = SdoStatus::timed_out;
  result_.abort_code = sdo_abort::timeout;
  const SdoMessage abort{SdoKind::abort,    server_, result_.index, result_.subindex, 0, 0,
                         sdo_abort::timeout};
  return encode_sdo(abort, /*to_server=*/true, ids_);
}

std::string describe(const SdoResult& result, std::int64_t timeout_ns) {
  char object[64];
  if (result.kind == SdoTransferKind::download && result.segmented) {
    std::snprintf(object, sizeof object, "SDO write 0x%04X:%02X (%u bytes)", unsigned{result.index},
                  unsigned{result.subindex}, result.length);
  } else if (result.kind == SdoTransferKind::download) {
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
      if (result.kind == SdoTransferKind::upload && result.segmented) {
        std::snprintf(detail, sizeof detail, " = %u bytes", result.length);
        return text + detail;
      }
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
