# a load model says how wrong it can be: the energy balance uses that bound
buses: [{name: sim0, interface: sim, max_load: 0.9}]
devices:
  master: {axes: [{bus: sim0, node: 1, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}]}
  slave: {axes: [{bus: sim0, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000,
                  load: {gravity: {amplitude: 0.5, phase: 1.5708}}}]}
