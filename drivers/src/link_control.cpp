#include "teleop/drivers/link_control.hpp"

#include <libsocketcan.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace teleop::drivers {

namespace {

// Reads interface flags and link type with an ordinary datagram socket: unlike a PF_CAN socket
// it exists on every kernel, so the checks work (and report clearly) where CAN is missing.
struct InterfaceQuery {
  InterfaceQuery() : fd(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {}
  ~InterfaceQuery() {
    if (fd >= 0) ::close(fd);
  }
  InterfaceQuery(const InterfaceQuery&) = delete;
  InterfaceQuery& operator=(const InterfaceQuery&) = delete;

  // Returns 0 or the errno.
  int ask(unsigned long request_code, const std::string& interface, ifreq& request) const {
    if (fd < 0) return errno;
    request = ifreq{};
    std::memcpy(request.ifr_name, interface.c_str(), interface.size() + 1);
    return ::ioctl(fd, request_code, &request) < 0 ? errno : 0;
  }

  int fd;
};

}  // namespace

std::string_view to_string(LinkState state) noexcept {
  switch (state) {
    case LinkState::error_active:
      return "error-active";
    case LinkState::error_warning:
      return "error-warning";
    case LinkState::error_passive:
      return "error-passive";
    case LinkState::bus_off:
      return "bus-off";
    case LinkState::stopped:
      return "stopped";
    case LinkState::sleeping:
      return "sleeping";
  }
  return "unknown";
}

std::string LinkControl::describe_failure(std::string_view action, int error_number) {
  std::string text(action);
  text += ": ";
  switch (error_number) {
    case EPERM:
    case EACCES:
      text +=
          "operation not permitted — the process lacks CAP_NET_ADMIN (run as root, or grant "
          "it with AmbientCapabilities=CAP_NET_ADMIN in the systemd unit)";
      break;
    case ENODEV:
      text += "no such interface";
      break;
    case EBUSY:
      text += "device busy — take the interface down first";
      break;
    case EOPNOTSUPP:
      text += "not supported by this interface's driver (vcan has no bit timing or restart)";
      break;
    case EINVAL:
      text +=
          "invalid argument — the driver refused the value (or the controller is not in the "
          "state this needs, e.g. restart outside bus-off)";
      break;
    case 0:
      // libsocketcan fails without errno when the kernel's reply lacks the attribute asked for.
      text += "the driver did not report it (not a CAN interface, or too old a kernel)";
      break;
    default:
      text += std::strerror(error_number);
      break;
  }
  return text;
}

LinkControl::LinkControl(std::string interface) : interface_(std::move(interface)) {
  if (interface_.empty()) throw CanError(interface_, "no interface name given");
  if (interface_.size() >= IFNAMSIZ) {
    throw CanError(interface_,
                   "interface name longer than " + std::to_string(IFNAMSIZ - 1) + " characters");
  }
  const InterfaceQuery query;
  ifreq request{};
  if (const int error_number = query.ask(SIOCGIFHWADDR, interface_, request); error_number != 0) {
    if (error_number == ENODEV) throw CanError(interface_, "no such interface", error_number);
    throw CanError(interface_, std::string("reading the link type: ") + std::strerror(error_number),
                   error_number);
  }
  if (request.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    throw CanError(interface_, "not a CAN interface (link type " +
                                   std::to_string(request.ifr_hwaddr.sa_family) + ", CAN is " +
                                   std::to_string(ARPHRD_CAN) + "); refusing to control it");
  }
}

namespace {
// libsocketcan returns -1 and, mostly, sets errno. Clearing errno first tells "no errno" apart.
template <typename Call>
void checked(const std::string& interface, std::string_view action, Call call) {
  errno = 0;
  if (call() != 0) {
    const int error_number = errno;
    throw CanError(interface, LinkControl::describe_failure(action, error_number), error_number);
  }
}
}  // namespace

LinkState LinkControl::state() const {
  int raw_state = 0;
  checked(interface_, "reading the CAN state",
          [&] { return can_get_state(interface_.c_str(), &raw_state); });
  switch (raw_state) {
    case CAN_STATE_ERROR_ACTIVE:
      return LinkState::error_active;
    case CAN_STATE_ERROR_WARNING:
      return LinkState::error_warning;
    case CAN_STATE_ERROR_PASSIVE:
      return LinkState::error_passive;
    case CAN_STATE_BUS_OFF:
      return LinkState::bus_off;
    case CAN_STATE_STOPPED:
      return LinkState::stopped;
    case CAN_STATE_SLEEPING:
      return LinkState::sleeping;
    default:
      throw CanError(interface_, "unknown CAN state " + std::to_string(raw_state));
  }
}

ErrorCounters LinkControl::error_counters() const {
  can_berr_counter counters{};
  checked(interface_, "reading the error counters",
          [&] { return can_get_berr_counter(interface_.c_str(), &counters); });
  return {counters.txerr, counters.rxerr};
}

bool LinkControl::is_up() const {
  const InterfaceQuery query;
  ifreq request{};
  if (const int error_number = query.ask(SIOCGIFFLAGS, interface_, request); error_number != 0) {
    throw CanError(interface_, describe_failure("reading the interface flags", error_number),
                   error_number);
  }
  return (request.ifr_flags & IFF_UP) != 0;
}

std::uint32_t LinkControl::bitrate() const {
  can_bittiming timing{};
  checked(interface_, "reading the bit timing",
          [&] { return can_get_bittiming(interface_.c_str(), &timing); });
  return timing.bitrate;
}

void LinkControl::set_bitrate(std::uint32_t bits_per_second) {
  checked(interface_, "setting the bitrate to " + std::to_string(bits_per_second) + " bit/s",
          [&] { return can_set_bitrate(interface_.c_str(), bits_per_second); });
}

std::uint32_t LinkControl::restart_ms() const {
  __u32 milliseconds = 0;
  checked(interface_, "reading restart-ms",
          [&] { return can_get_restart_ms(interface_.c_str(), &milliseconds); });
  return milliseconds;
}

void LinkControl::set_restart_ms(std::uint32_t milliseconds) {
  checked(interface_, "setting restart-ms to " + std::to_string(milliseconds),
          [&] { return can_set_restart_ms(interface_.c_str(), milliseconds); });
}

void LinkControl::restart() {
  checked(interface_, "restarting the controller",
          [&] { return can_do_restart(interface_.c_str()); });
}

void LinkControl::up() {
  checked(interface_, "bringing the interface up",
          [&] { return can_do_start(interface_.c_str()); });
}

void LinkControl::down() {
  checked(interface_, "taking the interface down", [&] { return can_do_stop(interface_.c_str()); });
}

}  // namespace teleop::drivers
