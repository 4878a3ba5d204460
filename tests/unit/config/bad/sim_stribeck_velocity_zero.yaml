# a Stribeck curve needs its characteristic velocity
buses: [{name: sim0, interface: sim, max_load: 0.9}]
devices:
  master: {axes: [{bus: sim0, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: sim0, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
sim:
  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0, stribeck: {breakaway: 0.15, velocity: 0}}
