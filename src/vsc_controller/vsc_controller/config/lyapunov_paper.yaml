# Lyapunov adaptive controller with the numbers of the paper (Tamaddoni and Taheri,
# DETC2008-49304): Gamma = diag(1e10, 1e10) read as the adaptation GAIN, D = diag(1e6, 1e6),
# (printed 10e9 and 10e6: the first read in MATLAB's e-notation, the second as 10^6, as
# NOTES section 3 does; README "The controller" on the other two readings),
# p^(0) = 0, no projection, desired yaw rate eq. 24 with V_char = 57.3 (read as m/s) and no
# friction cap. For the ideal loop: with one sample of delay at 1 kHz this D rings (damping
# ratio 0.23) and the estimates drift; see vsc_controller.tuning.
# Use: ros2 run vsc_controller controller --ros-args --params-file <this file>
/**:
  ros__parameters:
    controller:
      type: lyapunov
      preset: paper
      min_speed: 5.0            # m/s
      state_timeout: 0.05       # s
      mu: 0.9                   # unused without the cap
    reference:
      v_char: 57.3              # m/s
      friction_cap: false
      cap_k: 0.85
    lyapunov:
      d_v: 1.0e+6               # N s/m
      d_r: 1.0e+6               # N m s/rad
      gamma_f: 1.0e+10          # N/m (radians counted as 1), a gain
      gamma_r: 1.0e+10
      cf0: 0.0                  # N/rad
      cr0: 0.0
      projection: false
      cf_ref: 120000.0          # N/rad, the paper's Fig. 5 values (only for the reported V)
      cr_ref: 84000.0
