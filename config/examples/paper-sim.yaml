# The paper's §V setup (Franken, Misra, Stramigioli, IROS 2010, Table I) on emulated devices.
# Every value here is also the built-in default; the file spells them out as a template to tune.
rate_hz: 1000
joints: 1

velocity:
  cutoff_hz: 20            # filtered differentiation, for the PD and the damper

transparency:              # eq. 26
  slave_stiffness: 100     # k_ps, N/m (one value for all joints, or a list per joint)
  slave_damping: 10        # k_ds, N·s/m
  force_scale: 1           # master force = force_scale · measured interaction force

passivity:
  tank:
    initial_energy: 0.01   # J; covers the encoder noise in the first damper strokes
    desired_energy: 0.1    # H_d, J
    limit_torques: true    # never let requested work take the tank below zero
    prediction_margin: 2
  damper:
    alpha: 100             # eq. 1
  estimator:
    kind: windowed         # none | paper | exact | windowed
    window: 50             # samples
    noise_margin: 1.0      # noise terms scaled by 1 + noise_margin
  friction:                # of the slave device, per joint (a list) or for all (a map)
    coulomb: 0.1           # b_cs, N
    viscous: 2.0           # b_vs, N·s/m
    quantization_step: 9.58e-5   # encoder step, m
    noise_sigma: 5.0e-4          # AWGN standard deviation, m

sim:                       # the emulated plant, user and environment
  duration_s: 20
  substeps: 20             # integration steps per control period
  master: {mass: 0.1, coulomb: 0.0, viscous: 0.1}
  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0}
  environment: {wall_position: -0.2, stiffness: 20, damping: 100}
  user: {amplitude: 0.25, omega: 1.0}    # q_m(t) = A sin(omega t)
  encoder: {quantization_step: 9.58e-5, noise_sigma: 5.0e-4}
