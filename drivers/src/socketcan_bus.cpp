#include "teleop/drivers/socketcan_bus.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <utility>

#include "teleop/error.hpp"

namespace teleop::drivers {

static_assert(kDefaultErrorClasses ==
              (CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED));
static_assert(CanIdFilter::kStandardMask == CAN_SFF_MASK);
static_assert(CanIdFilter::kExtendedMask == CAN_EFF_MASK);

namespace {

constexpr std::int64_t kNanosPerSecond = 1'000'000'000;
// A kernel timestamp older than this is taken to be a wall-clock step, not a real age.
constexpr std::int64_t kMaxPlausibleAgeNs = kNanosPerSecond;
// While the transmit queue is full, wait at most this long for room before trying again: a
// full qdisc does not wake POLLOUT, so the wait must be short enough to notice room by retrying.
constexpr std::int64_t kSendRetryPauseNs = 20'000;

std::int64_t to_ns(const timespec& t) noexcept {
  return static_cast<std::int64_t>(t.tv_sec) * kNanosPerSecond + t.tv_nsec;
}

std::int64_t now_ns(clockid_t clock) noexcept {
  timespec t{};
  ::clock_gettime(clock, &t);
  return to_ns(t);
}

timespec to_timespec(std::int64_t ns) noexcept {
  timespec t{};
  t.tv_sec = static_cast<time_t>(ns / kNanosPerSecond);
  t.tv_nsec = static_cast<long>(ns % kNanosPerSecond);
  return t;
}

// Waits for `events` on fd for at most `timeout_ns` (> 0). Returns the revents, 0 on timeout or
// interruption (the caller loops on its deadline either way).
short wait_for(int fd, short events, std::int64_t timeout_ns) noexcept {
  pollfd entry{fd, events, 0};
  const timespec timeout = to_timespec(timeout_ns);
  const int ready = ::ppoll(&entry, 1, &timeout, nullptr);
  return ready > 0 ? entry.revents : short{0};
}

bool encode(const CanFrame& frame, can_frame& raw) noexcept {
  if (frame.size > CAN_MAX_DLEN || frame.fd) return false;
  std::memset(&raw, 0, sizeof raw);
  if (frame.error) {
    raw.can_id = (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  } else if (frame.extended) {
    if (frame.id > CAN_EFF_MASK) return false;
    raw.can_id = frame.id | CAN_EFF_FLAG;
  } else {
    if (frame.id > CAN_SFF_MASK) return false;
    raw.can_id = frame.id;
  }
  if (frame.remote) raw.can_id |= CAN_RTR_FLAG;
  raw.len = frame.size;
  std::copy_n(frame.data.begin(), frame.size, raw.data);
  return true;
}

void decode(const can_frame& raw, CanFrame& frame) noexcept {
  frame = CanFrame{};
  frame.error = (raw.can_id & CAN_ERR_FLAG) != 0;
  frame.extended = !frame.error && (raw.can_id & CAN_EFF_FLAG) != 0;
  frame.remote = !frame.error && (raw.can_id & CAN_RTR_FLAG) != 0;
  if (frame.error) {
    frame.id = raw.can_id & CAN_ERR_MASK;
  } else {
    frame.id = raw.can_id & (frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  }
  frame.size = std::min<std::uint8_t>(raw.len, CAN_MAX_DLEN);
  std::copy_n(raw.data, frame.size, frame.data.begin());
}

// Closes the descriptor if construction fails halfway.
class FdGuard {
 public:
  explicit FdGuard(int fd) noexcept : fd_(fd) {}
  ~FdGuard() {
    if (fd_ >= 0) ::close(fd_);
  }
  FdGuard(const FdGuard&) = delete;
  FdGuard& operator=(const FdGuard&) = delete;
  int release() noexcept { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

std::string hex(std::uint32_t value) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%X", static_cast<unsigned>(value));
  return text;
}

can_filter to_kernel_filter(const CanIdFilter& filter, std::string_view interface) {
  const std::uint32_t id_bits = filter.extended ? CAN_EFF_MASK : CAN_SFF_MASK;
  if ((filter.id & ~id_bits) != 0) {
    throw Error(
        ErrorKind::parameter,
        std::string(interface) + ": CAN filter id " + hex(filter.id) +
        (filter.extended ? " does not fit 29 bits" : " does not fit 11 bits (extended id?)"));
  }
  can_filter raw{};
  raw.can_id = filter.id | (filter.extended ? CAN_EFF_FLAG : 0U);
  // CAN_EFF_FLAG in the mask makes 11- and 29-bit frames with equal low bits distinct; RTR is
  // left out so that a filter takes both data and remote frames, as CanIdFilter::matches does.
  raw.can_mask = (filter.mask & id_bits) | CAN_EFF_FLAG;
  if (filter.inverted) raw.can_id |= CAN_INV_FILTER;
  return raw;
}

}  // namespace

std::string SocketCanBus::describe_open_error(SocketCanStep step, int error_number) {
  switch (step) {
    case SocketCanStep::create_socket:
      if (error_number == EAFNOSUPPORT) {
        return "socket(PF_CAN): address family not supported — the kernel has no CAN support "
               "(modprobe can can-raw)";
      }
      if (error_number == EPROTONOSUPPORT) {
        return "socket(PF_CAN, SOCK_RAW, CAN_RAW): protocol not supported — the CAN_RAW protocol "
               "is missing (modprobe can-raw)";
      }
      if (error_number == EACCES || error_number == EPERM) {
        return std::string("socket(PF_CAN): ") + std::strerror(error_number) +
               " — a security policy forbids CAN sockets to this process";
      }
      return std::string("socket(PF_CAN): ") + std::strerror(error_number);
    case SocketCanStep::find_interface:
      if (error_number == ENODEV) {
        return "no such interface (ip link add dev <name> type vcan, or check the name)";
      }
      return std::string("looking up the interface: ") + std::strerror(error_number);
    case SocketCanStep::check_type:
      if (error_number == 0) return "not a CAN interface";
      return std::string("reading the link type: ") + std::strerror(error_number);
    case SocketCanStep::check_up:
      if (error_number == 0) {
        return "interface is down (ip link set <name> up, after setting the bitrate on real "
               "hardware)";
      }
      return std::string("reading the interface flags: ") + std::strerror(error_number);
    case SocketCanStep::set_option:
      return std::string("setsockopt: ") + std::strerror(error_number);
    case SocketCanStep::bind:
      if (error_number == ENODEV) return "bind: no such CAN device";
      if (error_number == ENETDOWN) return "bind: interface is down";
      return std::string("bind: ") + std::strerror(error_number);
  }
  return std::strerror(error_number);
}

SocketCanBus::SocketCanBus(const SocketCanOptions& options)
    : interface_(options.interface),
      send_retry_budget_ns_(std::max<std::int64_t>(0, options.send_retry_budget_ns)) {
  const auto fail = [this](SocketCanStep step, int error_number) {
    throw CanError(interface_, describe_open_error(step, error_number), error_number);
  };
  if (interface_.empty()) throw CanError(interface_, "no interface name given");
  if (interface_.size() >= IFNAMSIZ) {
    throw CanError(interface_,
                   "interface name longer than " + std::to_string(IFNAMSIZ - 1) + " characters");
  }
  if (options.filters.size() > CAN_RAW_FILTER_MAX) {
    throw CanError(interface_, std::to_string(options.filters.size()) +
                                   " CAN filters, the kernel accepts at most " +
                                   std::to_string(CAN_RAW_FILTER_MAX));
  }
  std::vector<can_filter> kernel_filters;
  kernel_filters.reserve(options.filters.size());
  for (const CanIdFilter& filter : options.filters) {
    kernel_filters.push_back(to_kernel_filter(filter, interface_));
  }

  // The socket comes first: without kernel CAN support nothing else can work, and that is the
  // message a user of a CAN-less kernel needs.
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) fail(SocketCanStep::create_socket, errno);
  FdGuard guard(fd);

  ifreq request{};
  std::memcpy(request.ifr_name, interface_.c_str(), interface_.size() + 1);
  if (::ioctl(fd, SIOCGIFINDEX, &request) < 0) fail(SocketCanStep::find_interface, errno);
  const int index = request.ifr_ifindex;

  if (::ioctl(fd, SIOCGIFHWADDR, &request) < 0) fail(SocketCanStep::check_type, errno);
  if (request.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    throw CanError(interface_, "not a CAN interface (link type " +
                                   std::to_string(request.ifr_hwaddr.sa_family) + ", CAN is " +
                                   std::to_string(ARPHRD_CAN) + ")");
  }
  if (options.require_up) {
    if (::ioctl(fd, SIOCGIFFLAGS, &request) < 0) fail(SocketCanStep::check_up, errno);
    if ((request.ifr_flags & IFF_UP) == 0) fail(SocketCanStep::check_up, 0);
  }

  const auto set_option = [&](int level, int name, const void* value, socklen_t size,
                              const char* what) {
    if (::setsockopt(fd, level, name, value, size) < 0) {
      const int error_number = errno;
      throw CanError(interface_,
                     std::string("setsockopt(") + what + "): " + std::strerror(error_number),
                     error_number);
    }
  };
  if (!kernel_filters.empty()) {
    set_option(SOL_CAN_RAW, CAN_RAW_FILTER, kernel_filters.data(),
               static_cast<socklen_t>(kernel_filters.size() * sizeof(can_filter)),
               "CAN_RAW_FILTER");
  }
  const can_err_mask_t error_mask = options.error_classes & CAN_ERR_MASK;
  set_option(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &error_mask, sizeof error_mask, "CAN_RAW_ERR_FILTER");
  const int own = options.receive_own_frames ? 1 : 0;
  set_option(SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own, "CAN_RAW_RECV_OWN_MSGS");
  const int loopback = options.local_loopback ? 1 : 0;
  set_option(SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof loopback, "CAN_RAW_LOOPBACK");
  const int on = 1;
  set_option(SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on, "SO_TIMESTAMPNS");
  // The kernel then reports, with each frame, how many it dropped for lack of receive buffer.
  set_option(SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on, "SO_RXQ_OVFL");
  if (options.receive_buffer_bytes > 0) {
    set_option(SOL_SOCKET, SO_RCVBUF, &options.receive_buffer_bytes,
               sizeof options.receive_buffer_bytes, "SO_RCVBUF");
  }

  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = index;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) < 0) {
    fail(SocketCanStep::bind, errno);
  }
  fd_ = guard.release();
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

SendStatus SocketCanBus::send(const CanFrame& frame) noexcept {
  const std::int64_t deadline =
      send_retry_budget_ns_ > 0 ? now_ns(CLOCK_MONOTONIC) + send_retry_budget_ns_ : 0;
  return send_until(frame, deadline);
}

SendStatus SocketCanBus::send_until(const CanFrame& frame, std::int64_t deadline_ns) noexcept {
  can_frame raw;
  if (!encode(frame, raw)) {
    ++counters_.send_failures;
    last_error_ = EINVAL;
    return SendStatus::failed;
  }
  for (;;) {
    const ssize_t written = ::send(fd_, &raw, sizeof raw, MSG_DONTWAIT);
    if (written == static_cast<ssize_t>(sizeof raw)) {
      ++counters_.frames_sent;
      return SendStatus::sent;
    }
    const int error_number = written < 0 ? errno : EIO;  // a short write of a CAN frame is EIO
    if (error_number == EINTR) continue;
    if (error_number != ENOBUFS && error_number != EAGAIN) {
      ++counters_.send_failures;
      last_error_ = error_number;
      return SendStatus::failed;
    }
    const std::int64_t remaining = deadline_ns - now_ns(CLOCK_MONOTONIC);
    if (remaining <= 0) {
      ++counters_.send_would_block;
      last_error_ = error_number;
      return SendStatus::would_block;
    }
    ++counters_.send_retries;
    (void)wait_for(fd_, POLLOUT, std::min(remaining, kSendRetryPauseNs));
  }
}

SocketCanBus::ReadResult SocketCanBus::read_one(ReceivedFrame& out) noexcept {
  can_frame raw;
  iovec io{&raw, sizeof raw};
  // Room for the timestamp and the drop counter; on the stack, so no allocation.
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))];
  msghdr message{};
  message.msg_iov = &io;
  message.msg_iovlen = 1;
  message.msg_control = control;
  message.msg_controllen = sizeof control;

  ssize_t received;
  do {
    received = ::recvmsg(fd_, &message, MSG_DONTWAIT);
  } while (received < 0 && errno == EINTR);
  if (received < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) return ReadResult::empty;
    ++counters_.receive_failures;
    last_error_ = errno;
    return ReadResult::failed;
  }
  if (received != static_cast<ssize_t>(sizeof raw)) {
    ++counters_.receive_failures;  // not a classic frame: the socket never enabled CAN FD
    last_error_ = EIO;
    return ReadResult::failed;
  }

  bool have_timestamp = false;
  timespec kernel_time{};
  for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS) {
      std::memcpy(&kernel_time, CMSG_DATA(c), sizeof kernel_time);
      have_timestamp = true;
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      std::uint32_t dropped = 0;
      std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
      counters_.frames_dropped = dropped;  // the kernel's running total for this socket
    }
  }

  const std::int64_t monotonic_now = now_ns(CLOCK_MONOTONIC);
  out.timestamp_ns = monotonic_now;
  // CAN_RAW_RECV_OWN_MSGS: our own frame, given back when the controller sent it.
  out.own = (message.msg_flags & MSG_CONFIRM) != 0;
  if (have_timestamp && (message.msg_flags & MSG_CTRUNC) == 0) {
    const std::int64_t age = now_ns(CLOCK_REALTIME) - to_ns(kernel_time);
    if (age >= 0 && age <= kMaxPlausibleAgeNs) {
      out.timestamp_ns = monotonic_now - age;
    } else {
      ++timestamp_fallbacks_;
    }
  } else {
    ++timestamp_fallbacks_;
  }

  decode(raw, out.frame);
  ++counters_.frames_received;
  if (out.frame.error) ++counters_.error_frames;
  return ReadResult::frame;
}

ReceiveStatus SocketCanBus::receive(ReceivedFrame& out, std::int64_t deadline_ns) noexcept {
  bool error_reported = false;
  for (;;) {
    switch (read_one(out)) {
      case ReadResult::frame:
        return ReceiveStatus::frame;
      case ReadResult::failed:
        return ReceiveStatus::failed;
      case ReadResult::empty:
        break;
    }
    // POLLERR normally leaves its errno for the read above (ENETDOWN when the interface goes
    // down). If the read found neither a frame nor an error, waiting again would spin.
    if (error_reported) {
      ++counters_.receive_failures;
      last_error_ = EIO;
      return ReceiveStatus::failed;
    }
    const std::int64_t remaining = deadline_ns - now_ns(CLOCK_MONOTONIC);
    if (remaining <= 0) return ReceiveStatus::timeout;
    const short events = wait_for(fd_, POLLIN, remaining);
    error_reported = (events & (POLLERR | POLLNVAL)) != 0 && (events & POLLIN) == 0;
    // Readable, timed out or interrupted (EINTR): the next read or deadline check decides.
  }
}

std::size_t SocketCanBus::receive_batch(std::span<ReceivedFrame> out) noexcept {
  std::size_t taken = 0;
  while (taken < out.size() && read_one(out[taken]) == ReadResult::frame) ++taken;
  return taken;
}

}  // namespace teleop::drivers
