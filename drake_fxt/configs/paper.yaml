scenario:
  t_final: 20.0
  q0: [1.4, 0.8]
  qdot0: [0.0, 0.0]
  u_max: [50.0]
  disturbance_amplitude: 0.3
  q_desired:
    offset: [0.6, 0.3]
    cos_amplitude: [0.5, 0.0]
    sin_amplitude: [0.0, 0.8]
    frequency: [1.0, 1.0]
controller:
  M0: [2.0, 4.0]
  H1: [10.0, 10.0]
  H2: [10.0, 10.0]
  Lambda1: [5.0, 3.0]
  Lambda2: [5.0, 4.0]
  K1: [8.0, 8.0]
  K2: [8.0, 8.0]
  m1: 21
  n1: 17
  p1: 11
  q1: 17
  m2: 23
  n2: 17
  p2: 17
  q2: 23
  m3: 37
  n3: 29
  p3: 31
  q3: 33
  mu: 0.1
  kN: 5.0
  kd: 15.0
  r1: 3.0
  r2: 3.0
  r3: 0.9
  r4: 0.9
  k1: [1.0, 0.8]
  k2: [0.8, 1.0]
  sigma0: [1.5, 1.5]
  sigma_inf: [0.02, 0.02]
  varpi: [1.0, 1.0]
  eta: [3.0, 5.0]
  rbf_centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
  U: 0.0
  sign_width: 0.0
simulator:
  integration_scheme: runge_kutta3
  max_step_size: 0.0004
  accuracy: 0.0001
  use_error_control: false
  start_time: 0.0
  target_realtime_rate: 0.0
  publish_every_time_step: false
output:
  log_period: 0.001
name: paper
