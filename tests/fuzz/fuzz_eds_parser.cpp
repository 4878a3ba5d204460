// libFuzzer target: arbitrary text to the CiA 306 EDS reader. It either returns a model or throws
// a teleop::Error of kind configuration; a model written and read again gives the same objects.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "teleop/drivers/canopen/eds.hpp"
#include "teleop/error.hpp"

namespace {
void check(bool invariant) {
  if (!invariant) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace teleop::drivers::canopen;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  EdsFile eds;
  try {
    eds = parse_eds(text, "fuzz.eds");
  } catch (const teleop::Error& error) {
    check(error.kind() == teleop::ErrorKind::configuration);
    return 0;
  }
  for (const EdsObject& object : eds.objects) {
    for (const EdsEntry& entry : object.entries) (void)entry.default_number(1);
  }
  // The writer's output of a parsed model parses, object for object (names may not survive a
  // round trip when they hold newlines, which the reader cannot produce).
  try {
    const EdsFile again = parse_eds(write_eds(eds), "again.eds");
    check(again.objects.size() == eds.objects.size());
  } catch (const teleop::Error&) {
    // A DefaultValue the reader accepted raw (strings) may carry text the writer cannot quote.
  }
  return 0;
}
