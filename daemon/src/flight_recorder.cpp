#include "teleop/daemon/flight_recorder.hpp"

namespace teleop::daemon {

FlightRecorder::FlightRecorder(std::size_t capacity) : rows_(capacity) {}

FlightRow* FlightRecorder::begin_row() noexcept {
  open_ = nullptr;
  if (rows_.empty()) return nullptr;
  if (state_.load(std::memory_order_acquire) != State::recording) {
    missed_.fetch_add(1, std::memory_order_relaxed);
    return nullptr;
  }
  open_ = &rows_[next_];
  *open_ = FlightRow{};
  return open_;
}

void FlightRecorder::commit() noexcept {
  if (open_ == nullptr) return;
  const bool stop = open_->cause != StopCause::none;
  if (origin_ns_ < 0) origin_ns_ = open_->time_ns;
  open_ = nullptr;
  next_ = next_ + 1 == rows_.size() ? 0 : next_ + 1;
  if (count_ < rows_.size()) ++count_;
  // Release: the reader that sees `frozen` sees every row written before.
  if (stop) state_.store(State::frozen, std::memory_order_release);
}

const FlightRow& FlightRecorder::Rows::operator[](std::size_t i) const noexcept {
  const auto& r = recorder->rows_;
  const std::size_t oldest = recorder->count_ < r.size() ? 0 : recorder->next_;
  const std::size_t at = oldest + i;
  return r[at < r.size() ? at : at - r.size()];
}

FlightRecorder::Rows FlightRecorder::rows() const noexcept {
  if (!frozen()) return {this, 0};
  return {this, count_};
}

void FlightRecorder::release() noexcept {
  if (!frozen()) return;
  next_ = 0;
  count_ = 0;
  state_.store(State::recording, std::memory_order_release);
}

}  // namespace teleop::daemon
