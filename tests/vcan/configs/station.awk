# The operator's station on the rendered configs/one-bus.yaml (scenario 11, 11-station.sh):
#   awk -f station.awk one-bus.yaml > teleopd.yaml
# The slave starts 0.15 m from the master (reference.mode absolute), the user moves the master
# slowly (0.02 m at 1 rad/s: at most 0.02 m/s, under the align bound), and a dead-man input on
# master 0's bit 16 decides: sim.inputs press it at 3 s, release it at 10 s, press it at 12 s
# (plant time). Each edit must find its line: a template that moved fails here (edits < 5).
/^  mode: relative/ { print "  mode: absolute"; edits++; next }
/^  user: \{amplitude: 0.25, omega: 1.0\}/ { print "  user: {amplitude: 0.02, omega: 1.0}"; edits++; next }
/^  slave: \{mass: 0.1, coulomb: 0.1, viscous: 2.0\}/ {
  print "  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0, initial_position: -0.15}"; edits++; next
}
/^  duration_s: 20 / {
  print
  print "  inputs: [{at_s: 3.0, axis: master 0, bit: 16, value: true}, {at_s: 10.0, axis: master 0, bit: 16, value: false},"
  print "           {at_s: 12.0, axis: master 0, bit: 16, value: true}]"
  edits++; next
}
/^reference:/ {
  print "station:"
  print "  engage: input"
  print "  inputs:"
  print "    deadman: {axis: master 0, bit: 16}   # a switch on the master drive's 0x60FD, in its TPDO3"
  print "  align: {max_velocity: 0.05, max_acceleration: 0.5, tolerance: 0.002}"
  print "  master_damping: 0"
  print ""
  edits++
}
{ print }
END { if (edits != 5) { print "station.awk: " edits " of 5 edits applied" > "/dev/stderr"; exit 1 } }
