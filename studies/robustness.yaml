# drake-fxt sweep studies/robustness.yaml   (results: docs/robustness.md)
#
# 200 random scenarios of the paper's Section 4 case (20 s each), every one run by
# the paper's controller and by computed torque: 400 cases.  Each scenario draws
#   - q0 inside the prescribed envelope (16) at t = 0, whose bounds there are
#     q0[0] in (-0.4, 2.3) and q0[1] in (-0.9, 1.8); drawn 0.15 rad inside them;
#   - the disturbance amplitude a of tau_d = a sin(t) (the paper: 0.3 N m);
#   - a tip payload and a mass scale per link of the simulated arm (both
#     controllers keep the nominal model: computed torque inverts the nominal arm);
#   - the saturation bound u_max (the paper: 50 N m; gravity alone needs about
#     38 N m along the paper's q_d, more with heavier links and a payload).
base: paper
grid:
  controller.kind: [paper, computed_torque]
random:
  count: 200
  seed: 2026
  params:
    scenario.q0: {uniform: [[-0.25, -0.75], [2.15, 1.65]]}
    scenario.disturbance_amplitude: {uniform: [0.0, 3.0]}
    scenario.plant_mismatch.payload_mass: {uniform: [0.0, 0.5]}
    scenario.plant_mismatch.link_mass_scale: {uniform: [[0.8, 0.8], [1.3, 1.3]]}
    scenario.u_max: {uniform: [35.0, 70.0]}
save: metrics
