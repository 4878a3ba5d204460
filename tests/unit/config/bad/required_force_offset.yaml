buses: [{name: can0, interface: can0, max_load: 0.9}]
realtime: {enforce: false, cpu: -1}
transparency: {slave_stiffness: 40, slave_damping: 2}
passivity:
  friction: {coulomb: 0.05, viscous: 0.02, quantization_step: 7.67e-6, noise_sigma: 5.0e-6}
  balance: {slave_mass: 0.02, conservative_force: 0}
safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 3.0, min_tank_energy: 0.0, drive_deadline_ms: 3}
calibration: {travel: [-0.5, 0.5], max_velocity: 1.0, max_torque: 2.0, stiffness: 20, damping: 1}
devices:
  force_sensor: {bus: can0, node: 10, raw_type: i32, first_tpdo: 1, scale: 1.0e-4}
  master: {axes: [{bus: can0, node: 1, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594, gear_ratio: 50, rated_torque_mnm: 180}]}
  slave: {axes: [{bus: can0, node: 2, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594, gear_ratio: 50, rated_torque_mnm: 180}]}
