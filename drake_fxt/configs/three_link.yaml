# drake-fxt: the paper's controller on the shipped 3-link planar arm (5 s).
#   drake-fxt simulate --config three_link
# The arm: drake_fxt/plant/models/three_link_arm.urdf (links 0.6, 0.5, 0.4 m;
# 3, 2, 1 kg; joints +-2.9 rad; effort limits 80, 40, 15 N m via <transmission>s).
# Absent keys take the values of drake_fxt/configs/paper.yaml, broadcast to the
# three joints where the paper gives one value for every joint (H1, H2, K1, K2,
# sigma0, sigma_inf, varpi, ...).  "paper" below marks the paper's Section 4
# value; "chosen" a value picked for this arm, with the reason.  The gains come
# from benchmarks/tune_three_link.py; docs/three_link.md records that search.

scenario:
  model:                        # the arm (README, "scenario.model"); n = 3 controlled joints
    file: package://drake_fxt/three_link_arm.urdf
                                # no gravity key: Drake's default, 9.81 m/s^2 along -z
  t_final: 5.0                  # simulated time (s)
  q0: [1.1, 0.7, 0.1]           # chosen: z1(0) = q0 - q_d(0) = (0.3, 0.4, -0.4) rad, an initial
                                # error like the paper's (0.3, 0.5), inside the envelope
                                # (-1.5, 1.5) at t = 0
  qdot0: [0.0, 0.0, 0.0]        # paper (rad/s)
  u_max: model                  # the URDF's effort limits: 80, 40, 15 N m for saturation (2)
  disturbance_amplitude: 0.3    # paper: tau_d = 0.3 sin(t) on every joint (N m)
  q_desired:                    # chosen: q_d = offset + cos_amplitude cos(w t) + sin_amplitude sin(w t)
    offset: [0.5, 0.3, 0.2]     #   q1 in [0.2, 0.8], q2 in [-0.1, 0.7], q3 in [-0.1, 0.5] rad:
    cos_amplitude: [0.3, 0.0, 0.3]  # well inside the joints' +-2.9 rad; along the path
    sin_amplitude: [0.0, 0.4, 0.0]  # gravity needs at most 37.3, 11.4, 1.6 N m and
    frequency: [1.0, 1.5, 2.0]  #   M q_d'' + C q_d' + G at most 39.3, 12.2, 1.8 N m (w, rad/s)
  plant_mismatch:               # none: the simulated arm is the model file
    link_mass_scale: [1.0, 1.0, 1.0]
    payload_mass: 0.0

controller:
  kind: paper
  implementation: auto          # compiled (the fused loop is the paper's 2-link arm only)
  M0: [3.5, 0.67, 0.054]        # chosen: diag M(q) at q = offset (3.46, 0.667, 0.054), as the
                                # designed inertia of (3) stands for the arm's; see the search
  H1: [10.0, 10.0, 10.0]        # paper: auxiliary system gains (24)
  H2: [10.0, 10.0, 10.0]
  Lambda1: [5.0, 5.0, 5.0]      # sliding surface gains (29): chosen by the search
  Lambda2: [5.0, 5.0, 5.0]
  K1: [8.0, 8.0, 8.0]           # control gains (41)
  K2: [8.0, 8.0, 8.0]
  m1: 21                        # paper: exponents of (24)
  n1: 17
  p1: 11
  q1: 17
  m2: 23                        # paper: exponents of (29)-(30)
  n2: 17
  p2: 17
  q2: 23
  m3: 37                        # paper: exponents of (41)-(43)
  n3: 29
  p3: 31
  q3: 33
  mu: 0.1                       # paper: switching threshold of phi (30)
  kN: 0.225                     # ||W*||_F^2 = kN theta* (Remark 1)
  kd: 15.0                      # adaptive gain of tau_hat (43)
  r1: 3.0                       # paper: leakage gains of (42)-(43)
  r2: 3.0
  r3: 0.9
  r4: 0.9
  k1: [1.0, 1.0, 1.0]           # chosen: lower envelope coefficients k1i of (16)
  k2: [1.0, 1.0, 1.0]           # chosen: upper envelope coefficients k2i of (16)
  sigma0: [1.5, 1.5, 1.5]       # paper: sigma_i(0) of (17)/(56)
  sigma_inf: [0.02, 0.02, 0.02] # paper: sigma_i(inf)
  varpi: [1.0, 1.0, 1.0]        # paper: decay rate of sigma_i (1/s)
  eta: [3.0, 3.0, 3.0]          # chosen: RBF width of each joint's network (14)
  rbf_centers: [-1.0, -0.5, 0.0, 0.5, 1.0]  # paper: 1-D centres; the grid is their 6-fold product
  U: 0.0                        # as paper.yaml: bound of |u - v| in (2); the paper gives none
  sign_width: 0.0               # paper: exact sign()

simulator:                      # as paper.yaml (docs/paper-notes.md, Integration)
  integration_scheme: runge_kutta3
  max_step_size: 0.01
  accuracy: 0.001
  use_error_control: true

output:
  log_period: 0.001             # sampling period of every logged signal (s)
