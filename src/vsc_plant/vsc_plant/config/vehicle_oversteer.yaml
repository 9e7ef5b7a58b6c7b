# Vehicle preset "oversteer": an oversteer-prone car to show what the controller prevents.
# Backbone: CommonRoad vehicle 2 (BMW 320i), PyPI commonroad-vehicle-models 3.0.2,
# vehiclemodels/parameters/parameters_vehicle2.yaml (Althoff & Wuersching 2020, Tab. 6), with the
# SAME tyres as the sedan (TNO 205/60 R15) scaled to the same axle cornering stiffnesses
# (120,000 / 84,000 N/rad at static load). With its 55/45 weight split that gives
# K_us = (m/L)(b/Cf - a/Cr) = -8.1e-4 rad/(m/s^2): oversteer, critical speed sqrt(L/|K_us|) = 56.5 m/s
# (shared/reference/README.md). Tags as in vehicle_sedan.yaml; [CR2] = the vehicle-2 file.
vehicle:
  name: "BMW 320i (CommonRoad vehicle 2) on the sedan's tyres"
  mass: 1093.2952334674046            # kg                  [CR2 m, MASS]
  sprung_mass: 965.7108098804363      # kg                  [CR2 m_s, SMASS]
  unsprung_mass_front: 63.7921826056784   # kg              [CR2 m_uf, UMASSF]
  unsprung_mass_rear: 63.7921826056784    # kg              [CR2 m_ur, UMASSR]
  yaw_inertia: 1791.5995300122856     # kg m^2              [CR2 I_z, IZZ]
  sprung_roll_inertia: 207.26524557936952   # kg m^2        [CR2 I_Phi_s, IXS]
  sprung_pitch_inertia: 1565.8178787125541  # kg m^2        [CR2 I_y_s, IYS]
  sprung_yaw_inertia: 1577.2          # kg m^2              [derived] I_z - m_uf a^2 - m_ur b^2
  roll_yaw_product: 0.0               # kg m^2              [CR2 I_xz_s, IXZ]
  a: 1.1561957064                     # m                   [CR2 a, LENA] (the sprung CoM's, taken as the whole car's; the whole CoM is 1.6 cm further back: critical speed 52.3 instead of 56.5 m/s, README)
  b: 1.4227170936                     # m                   [CR2 b, LENB]
  track_front: 1.38684                # m                   [CR2 T_f, TRWF]
  track_rear: 1.36398                 # m                   [CR2 T_r, TRWB]
  cg_height: 0.5748689544             # m                   [CR2 h_cg, HCG]
  sprung_cg_height: 0.61373004        # m                   [CR2 h_s, HS]
  roll_centre_height_front: 0.0       # m                   [CR2 h_raf, HRAF]
  roll_centre_height_rear: 0.0        # m                   [CR2 h_rar, HRAR]
  roll_stiffness_front: 30430.6       # N m/rad             [CR-mb] 0.5 K_sf T_f^2 - K_tsf = 0.5*24453.14*1.38684^2 + 6914.88
  roll_stiffness_rear: 20908.9        # N m/rad             [CR-mb] 0.5*19635.50*1.36398^2 + 2643.60
  roll_damping_front: 1717.8          # N m s/rad           [CR-mb] 0.5*1786.24*1.38684^2
  roll_damping_rear: 1534.0           # N m s/rad           [CR-mb] 0.5*1649.08*1.36398^2
  unsprung_cg_height: 0.304           # m                   [ASSUMED] wheel centre of the sedan's tyre
  wheel_inertia: 1.7                  # kg m^2              [CR2 I_y_w]
  rolling_radius: 0.304               # m                   [TNO] same tyre as the sedan
  slip_stiffness_front: 59595.0       # N per unit slip     [TNO] MF94 BCD_x at the static front tyre load 2.957 kN
  slip_stiffness_rear: 45871.0        # N per unit slip     [TNO] BCD_x at the static rear tyre load 2.403 kN
  cornering_scale_front: 1.3412       # -                   [derived] 60,000 N/rad per tyre at 2.957 kN (a3 sin(2 atan(Fz/a4)) = 44,736 N/rad unscaled)
  cornering_scale_rear: 1.0932        # -                   [derived] 42,000 N/rad per tyre at 2.403 kN (38,418 N/rad unscaled)
  relaxation_length_front: 0.381      # m                   [TNO] 60,000 / 157,632.5
  relaxation_length_rear: 0.266       # m                   [TNO] 42,000 / 157,632.5
  roll_steer_front: 0.0               # rad/rad             [ASSUMED]
  roll_steer_rear: 0.0                # rad/rad             [ASSUMED]
  compliance_steer_front: 0.0         # rad/N               [ASSUMED]
  compliance_steer_rear: 0.0          # rad/N               [ASSUMED]
  steering_ratio: 16.0                # -                   [ASSUMED] as the sedan
  max_road_wheel_angle: 1.066         # rad                 [CR2 steering.max]
  brake_torque_max_front: 2500.0      # N m                 [ASSUMED] as the sedan
  brake_torque_max_rear: 1200.0       # N m                 [ASSUMED] as the sedan
  rolling_resistance: 0.0             # -                   as the sedan
  drag_area: 0.0                      # m^2                 as the sedan
