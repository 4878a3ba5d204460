#pragma once
// CanBus over a Linux SocketCAN raw socket (PF_CAN, SOCK_RAW, CAN_RAW) bound to one interface.
//
// Construction is the start-up boundary: it opens and configures the socket and throws CanError
// naming the interface and the reason. Everything after that (send, receive, receive_batch,
// counters) is real-time safe: noexcept, no allocation, non-blocking sockets, and the only
// system calls are send/recvmsg/ppoll on the socket and clock_gettime.
//
// Receive timestamps: the socket asks for SO_TIMESTAMPNS, the kernel's software receive time in
// CLOCK_REALTIME. It is turned into CLOCK_MONOTONIC by its age: monotonic_now - (realtime_now -
// kernel_realtime), both clocks read right after recvmsg. This keeps the monotonic clock's
// immunity to wall-clock steps except for a step that lands between reception and the read (at
// most one period); an age that is negative or over one second is taken as such a step, and
// the frame is stamped with the read time instead (counted in timestamp_fallbacks()). A frame
// without a timestamp (the kernel did not attach one) is stamped with the read time too.
// SO_TIMESTAMPING's hardware stamps were not chosen: they are in the adapter's clock, and few
// CAN adapters provide them.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/can_error.hpp"
#include "teleop/drivers/can_filter.hpp"
#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers {

// Error classes delivered by default: the ones that change what the cycle must do. Bus errors
// and missing ACKs are left out because a lone node on a bus reports them for every frame.
// CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED (checked in the source).
inline constexpr std::uint32_t kDefaultErrorClasses = 0x0145;

struct SocketCanOptions {
  std::string interface;             // "can0", "vcan0"
  std::vector<CanIdFilter> filters;  // kernel CAN_RAW_FILTER; empty = receive every id
  std::uint32_t error_classes = kDefaultErrorClasses;  // CAN_RAW_ERR_FILTER; 0 = no error frames
  // How long send() keeps retrying while the transmit queue is full (ENOBUFS/EAGAIN), measured
  // from the call. Keep it a small part of the period; 0 means one attempt.
  std::int64_t send_retry_budget_ns = 100'000;
  bool receive_own_frames = false;  // CAN_RAW_RECV_OWN_MSGS
  bool local_loopback = true;       // CAN_RAW_LOOPBACK: other sockets on this host see our frames
  int receive_buffer_bytes = 0;     // SO_RCVBUF; 0 keeps the kernel default
  bool require_up = true;           // refuse an interface that is administratively down
};

// What was being done when opening failed; used to phrase CanError messages.
enum class SocketCanStep : std::uint8_t {
  create_socket,   // socket(PF_CAN, SOCK_RAW, CAN_RAW)
  find_interface,  // SIOCGIFINDEX
  check_type,      // SIOCGIFHWADDR: is it a CAN interface?
  check_up,        // SIOCGIFFLAGS
  set_option,      // setsockopt
  bind,            // bind to the interface
};

class SocketCanBus final : public CanBus {
 public:
  // Throws CanError ("vcan0: no such interface", "can0: socket(PF_CAN): address family not
  // supported — ...") and a parameter Error for a filter that cannot be valid.
  explicit SocketCanBus(const SocketCanOptions& options);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  // Real-time. Retries a full transmit queue until now + send_retry_budget_ns.
  [[nodiscard]] SendStatus send(const CanFrame& frame) noexcept override;
  // Real-time. Retries a full transmit queue until the absolute CLOCK_MONOTONIC deadline.
  [[nodiscard]] SendStatus send_until(const CanFrame& frame, std::int64_t deadline_ns) noexcept;
  // Real-time. EINTR restarts the wait with the time that is left, never past the deadline.
  [[nodiscard]] ReceiveStatus receive(ReceivedFrame& out,
                                      std::int64_t deadline_ns) noexcept override;
  [[nodiscard]] std::size_t receive_batch(std::span<ReceivedFrame> out) noexcept override;

  [[nodiscard]] BusCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] std::string_view name() const noexcept override { return interface_; }

  // errno of the most recent send or receive failure (0 if none), for supervision.
  [[nodiscard]] int last_error() const noexcept { return last_error_; }
  [[nodiscard]] std::uint64_t timestamp_fallbacks() const noexcept { return timestamp_fallbacks_; }
  [[nodiscard]] int native_handle() const noexcept { return fd_; }

  // The wording of an opening failure, exposed so that it is tested on machines without CAN.
  [[nodiscard]] static std::string describe_open_error(SocketCanStep step, int error_number);

 private:
  enum class ReadResult : std::uint8_t { frame, empty, failed };
  ReadResult read_one(ReceivedFrame& out) noexcept;

  std::string interface_;
  int fd_ = -1;
  std::int64_t send_retry_budget_ns_ = 0;
  BusCounters counters_{};
  int last_error_ = 0;
  std::uint64_t timestamp_fallbacks_ = 0;
};

}  // namespace teleop::drivers
