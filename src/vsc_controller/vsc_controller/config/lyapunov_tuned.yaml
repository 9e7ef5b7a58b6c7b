# Lyapunov adaptive controller tuned for the loop this stack runs: 1 kHz, designed for one
# sample of transport delay (plant -> controller -> allocator -> plant), the worse case (none
# in lockstep; one for a late answer in real time). D22 = 1e5 keeps the sampled yaw-error
# loop at a damping ratio >= 0.5 with up to 10 ms of unmodelled actuator/slip lag;
# Gamma = 1e8 is a decade below the gain at which a 2-DOF study with saturating tyres first
# failed; projection keeps each estimate in [0, 2.5e5] N/rad; friction cap on. How these
# were chosen: python -m vsc_controller.tuning (module docstring). To be retuned on the
# 8-DOF plant.
/**:
  ros__parameters:
    controller:
      type: lyapunov
      preset: tuned
      min_speed: 5.0            # m/s
      state_timeout: 0.05       # s
      mu: 0.9                   # friction used by the cap
    reference:
      v_char: 57.3              # m/s
      friction_cap: true
      cap_k: 0.85
    lyapunov:
      d_v: 1.0e+5               # N s/m (multiplies v - v_d = 0: no effect)
      d_r: 1.0e+5               # N m s/rad
      gamma_f: 1.0e+8           # N/m (radians counted as 1)
      gamma_r: 1.0e+8
      cf0: 0.0                  # N/rad
      cr0: 0.0
      projection: true
      cf_min: 0.0
      cf_max: 250000.0
      cr_min: 0.0
      cr_max: 250000.0
      cf_ref: 120000.0
      cr_ref: 84000.0
