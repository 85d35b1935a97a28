env:
  num_envs: 16
  control_interval: 1.0
  sub_step: 0.1
  integrator: rk4
  episode_length: 2307.0
  U0: 7.7175
  start_cross_track_max: 189.4
  start_heading_error_max_deg: 25.0
  corridor: 947.0
  dtype: float32
  compile: true
  validate_actions: true
  observe_rudder: false
  observe_previous_action: false
  observe_yaw_rate: false
  observe_path_preview: false
  path:
    kind: random_line
    length: 20000.0
    waypoints: []
    switch_radius: 400.0
    turn_radius: 0.0
    legs: 4
    leg_length_min: 2500.0
    leg_length_max: 3500.0
    turn_deg_min: 30.0
    turn_deg_max: 90.0
reward:
  kind: boundary
  b: 10.0
  a: 1.0
  sigma: 10.0
  c_delta_dot: 0.0
  rudder_rate_on: actual
current:
  kind: none
  speed: 0.9
  direction_deg: 45.0
  speed_min: 0.0
  speed_max: 2.0
  speed_time_constant: 300.0
  direction_time_constant: 300.0
  speed_diffusion: 0.01
  direction_diffusion_deg: 0.5
  speed_deviation_max: 0.5
  direction_deviation_max_deg: 30.0
sse:
  enabled: false
  k_i: 0.01
  limit: 30.0
  band: 20.0
  rate_band: 0.2
  reset_on_switch: true
wind:
  kind: none
  speed_min: 10.0
  speed_max: 10.0
  direction_deg: 0.0
  direction_spread_deg: 180.0
  gust_time_constant: 30.0
  gust_speed_diffusion: 0.516
  gust_direction_diffusion_deg: 2.58
  gust_speed_deviation_max: 6.0
  gust_direction_deviation_max_deg: 30.0
waves:
  kind: none
  Hs_min: 2.0
  Hs_max: 2.0
  peak_period_min: 9.0
  peak_period_max: 9.0
  gamma: 3.3
  direction_deg: 0.0
  direction_spread_deg: 180.0
  components: 40
  frequency_min: 0.2
  frequency_max: 2.0
  frequency_seed: 0
  drift: true
  wave_frequency_motion: true
vessel:
  name: tanker
  shaft_rpm: null
  water_depth: 100.0
guidance:
  kind: tuned
  lookahead_lengths: null
  omega_n: null
  zeta: null
  ilos_kappa: null
  preview_lengths: null
  heading_integral: null
  disturbances: calm
agent:
  actor_hidden:
  - 400
  - 300
  critic_hidden:
  - 400
  - 300
  actor_lr: 0.000824
  critic_lr: 0.00067
  tau: 0.0347
  gamma: 0.9957
  batch_size: 64
  n_steps: 3
  preactivation_penalty: 0.01
  observation_scale:
  - 50.0
  - 5.0
  - 1.0
  - 0.01
  - 1.0
  - 1.0
  updates_per_frame: 0.0625
exploration:
  kind: auto
  theta: 0.15
  sigma: 0.294
  dt: 1.0
  eps_end: 0.2
  annealing_frames: null
  sigma_scale: 1.0
train:
  device: cpu
  seed: 2
  iterations: 12
  buffer_size: 1000000
  eval_interval: 1
  checkpoint_interval: 5
  num_threads: 1
  flush_denormal: true
  compile_update: true
  progress: false
  resume: null
  init_from: null
  stop_above_los: false
eval:
  num_envs: 16
  seed: 2018
  actor: online
logger:
  rerun: false
  rerun_ships: 4
  hull_every: 10
  backend: ''
  learning_curve: true
