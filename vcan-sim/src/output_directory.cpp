#include "teleop/sim/output_directory.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "teleop/error.hpp"

namespace teleop::sim {

void make_output_directory(const std::string& dir, const std::string& option) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  std::string reason;
  if (ec) {
    reason = ec.message();
  } else if (!std::filesystem::is_directory(dir, ec)) {
    reason = "not a directory";
  } else if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    reason = std::strerror(errno);
  }
  if (!reason.empty()) throw Error(ErrorKind::system, option + " " + dir + ": cannot create the directory: " + reason);
}

}  // namespace teleop::sim
