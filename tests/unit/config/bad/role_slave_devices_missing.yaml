rate_hz: 1000
buses: [{name: sim0, interface: sim, max_load: 0.9}]
safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5.0, min_tank_energy: 0.0, drive_deadline_ms: 3}
role: slave
network: {timeout_ms: 50}
