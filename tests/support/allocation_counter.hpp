#pragma once
// The tests' name for the daemon's allocation counter (daemon/src/allocation_counter.cpp, which
// each zero-allocation test executable links).
#include "teleop/daemon/allocation_counter.hpp"

namespace teleop::testing {
using daemon::AllocationScope;
using daemon::allocations_on_this_thread;
}  // namespace teleop::testing
