#pragma once
// The simulator's view of what the emulated devices are: the configuration's plain structs
// (teleop/config/plant_model.hpp, the `sim:` section), under the simulator's names, and the
// physics of them that the plant integrates (plant.hpp).
#include "teleop/config/plant_model.hpp"

namespace teleop::sim {

using config::DeviceModel;
using config::EncoderModel;
using config::PlantModel;
using config::UserMotion;
using config::WallModel;

// Force of the wall on the slave at position q, velocity v (eq. 25).
[[nodiscard]] double wall_force(const WallModel& wall, double q, double v) noexcept;
// Force of the device's end stops at position q (a spring past each; 0 without end stops).
[[nodiscard]] double end_stop_force(const DeviceModel& device, double q) noexcept;
// The Coulomb-type friction magnitude of `device`, N, for motion in `direction` (+1 or -1) at
// velocity v and position q; at v = 0 it is the static friction. Never negative.
[[nodiscard]] double coulomb_magnitude(const DeviceModel& device, double direction, double v, double q) noexcept;

}  // namespace teleop::sim
