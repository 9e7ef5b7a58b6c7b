# Parameters of the `plant` node: the paper's scenario (Tamaddoni & Taheri 2008, "Simulation
# results": constant 80 km/h, 80 deg step steer) on the sedan preset.
# Run: ros2 run vsc_plant plant --ros-args --params-file <this file>
#  or: .venv/bin/plant --ros-args --params-file <this file>
# Every value can be overridden with -p name:=value. Units: SI unless the name says otherwise.
/**:
  ros__parameters:
    mode: lockstep              # wait for the brake torque answering each state
    dt: 0.001                   # s, RK4 step (issue 2: 1 ms default; see README "Accuracy of the step")
    control_period: 0.001       # s, published state period = the controller's sample time
    duration: 10.0              # s of simulation time, then the node ends (0 = until stopped)
    lockstep_timeout: 1.0       # s (wall), then zero torque and a counted miss
    brake_timeout: 0.05         # s (sim), realtime: older newest brake torque -> zero [ASSUMED: as allocator.watchdog_timeout]
    max_catch_up: 0.04          # s (wall), realtime: missed periods still integrated after a late tick; below controller.state_timeout and allocator watchdog_timeout (0.05 s), else /clock jumps past them and both restart (test_run.py); stalls measured here reached 28 ms
    peer_wait: 10.0             # s (wall) to wait for the other nodes at start-up
    mu: 1.0                     # dry asphalt, the surface the TNO tyre set describes
    longitudinal_model: linear  # paper eq. 6 (saturated at the friction limit); 'combined' for MF'94 combined slip
    tyre_model: mf94            # paper: Magic Formula '94 lateral force and aligning moment
    tyre_set: tno_205_60R15
    min_slip_speed: 3.0         # m/s, floor of the slip denominators (standstill, locked wheels)
    backend: python             # RK4 step in Python (the reference) or 'numba' (compiled, same results)
    vehicle:
      preset: sedan             # vsc_plant/config/vehicle_sedan.yaml (every number sourced there)
    steer:
      maneuver: step
      amplitude_deg: 80.0       # steering-wheel angle (paper: "step steering input of 80 degrees")
      start_time: 1.0           # s of straight running first
      rise_time: 0.1            # s, ISO 7401-like ramp (0 = the paper's ideal step)
    speed:
      mode: hold                # paper: "constant vehicle speed of 80 km/h"
      target_kmh: 80.0
      time_constant: 0.5
      drive_split_front: 0.5
      # [ASSUMED] no engine data in the stored material: the upper end of compact-car engines,
      # high enough that the paper's constant-speed runs never reach it (at most 71 kW and
      # 1.0 kN m in the paper step with each controller, 80 km/h); it keeps a keeper that fights the
      # brakes physical (before it, one braked wheel let the keeper spin free wheels to 1,500 rad/s).
      max_power_kw: 90.0        # kW at the wheels
      max_torque: 2200.0        # N m at the wheels in total (first gear)
