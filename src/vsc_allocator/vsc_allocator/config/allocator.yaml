# Parameters of the vsc_allocator node (ROS 2 params file). Every value here is the
# default declared in the code (vsc_allocator/*.py specs); edit to override.
# Run: allocator --ros-args --params-file <this file>
/**:
  ros__parameters:
    use_sim_time: true
    control_period: 0.001          # s, the controller's period (discretises actuator and slip limiter)
    watchdog_timeout: 0.05         # s of node-clock (sim) time without a valid wrench -> zero torque
    allocator:
      method: rule                 # rule (van Zanten, production) | cls (constrained least squares)
      cls_objective: force         # cls only: force (min total brake force) | utilisation (min sum F^2/(mu Fz))
      mu: 1.0                      # tyre-road friction assumed for the force limits
      load_transfer: true          # normal loads with load transfer from a_x = 0, a_y = u r
      lateral_reserve: false       # true: limit to sqrt((mu Fz)^2 - Fy^2), Fy from a_y (no braking at the limit)
      min_speed: 3.0               # m/s, no braking planned below this forward speed
      yaw_rate_deadband: 0.02      # rad/s, rule: |r| below this does not decide the turn direction
      steer_deadband: 0.005        # rad, rule: |steer| below this does not decide it either
    slip:
      enabled: true                # ABS-like torque ceiling per wheel
      target: 0.1                  # largest braking slip |kappa|, below the tyre's force peak
      time_constant: 0.01          # s, approach of the wheel speed to the target slip
      min_speed: 1.0               # m/s, floor on the slip's reference speed (not the plant's 3 m/s: vsc_allocator.slip_limiter)
    actuator:
      lag_enabled: false           # first-order brake pressure lag
      tau: 0.05                    # s
      rate_limit_enabled: false    # brake torque rate limit
      rate_limit: 10000.0          # N m/s
    vehicle:
      preset: sedan                # vehicle.<field> overrides one number of the preset (see vsc_plant)
