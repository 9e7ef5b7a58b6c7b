# Vehicle preset "sedan": the paper's car (Tamaddoni & Taheri 2008 give only its axle cornering
# stiffnesses, about 120,000 N/rad front and 84,000 N/rad rear). Backbone: CommonRoad vehicle 1
# (Ford Escort), "based on the DOT vehicle dynamics", PyPI commonroad-vehicle-models 3.0.2,
# vehiclemodels/parameters/parameters_vehicle1.yaml (Althoff & Wuersching, "CommonRoad: Vehicle
# Models", 2020, Tab. 6), with tyre-derived values from the TNO 205/60 R15 MF6.2 file, as vetted
# in shared/reference/sedan-escort.yaml. Its 63/37 weight split reproduces the paper's
# front/rear stiffness ratio (1.43) and gives mild understeer.
# Tags: [CR1] = that file verbatim; [CR-mb] = derived with the equations of CommonRoad's
# multi-body model (vehicle_dynamics_mb.py); [TNO] = TNO_car205_60R15.tir; [derived] = computed
# here from the other numbers as stated; [ASSUMED] = no public source found, engineering value.
vehicle:
  name: "Ford Escort (CommonRoad vehicle 1)"
  mass: 1225.8878467253344            # kg                  [CR1 m, MASS]
  sprung_mass: 1094.542720290477      # kg                  [CR1 m_s, SMASS]
  unsprung_mass_front: 65.67256321742863  # kg              [CR1 m_uf, UMASSF]
  unsprung_mass_rear: 65.67256321742863   # kg              [CR1 m_ur, UMASSR]
  yaw_inertia: 1538.8533713561394     # kg m^2              [CR1 I_z, IZZ] (used as the whole-vehicle yaw inertia, as in CommonRoad's single-track models)
  sprung_roll_inertia: 244.04723069965206   # kg m^2        [CR1 I_Phi_s, IXS]
  sprung_pitch_inertia: 1342.2597688480864  # kg m^2        [CR1 I_y_s, IYS]
  sprung_yaw_inertia: 1338.05         # kg m^2              [derived] I_z - m_uf a^2 - m_ur b^2 (unsprung masses at the axles)
  roll_yaw_product: 0.0               # kg m^2              [CR1 I_xz_s, IXZ]
  a: 0.88392                          # m                   [CR1 a, LENA] (given for the sprung CoM, taken as the whole car's; the whole CoM is 3.3 cm further back, which would give K_us 0.70e-3 instead of 1.05e-3 rad/(m/s^2): README)
  b: 1.50876                          # m                   [CR1 b, LENB]
  track_front: 1.389888               # m                   [CR1 T_f, TRWF]
  track_rear: 1.423416                # m                   [CR1 T_r, TRWB]
  cg_height: 0.557784                 # m                   [CR1 h_cg, HCG]
  sprung_cg_height: 0.59436           # m                   [CR1 h_s, HS]
  roll_centre_height_front: 0.0       # m                   [CR1 h_raf, HRAF] (CommonRoad puts the roll axis on the ground)
  roll_centre_height_rear: 0.0        # m                   [CR1 h_rar, HRAR]
  roll_stiffness_front: 34031.7       # N m/rad             [CR-mb] 0.5 K_sf T_f^2 - K_tsf
  roll_stiffness_rear: 22184.2        # N m/rad             [CR-mb] 0.5 K_sr T_r^2 - K_tsr
  roll_damping_front: 1409.6          # N m s/rad           [CR-mb] 0.5 K_sdf T_f^2
  roll_damping_rear: 1478.4           # N m s/rad           [CR-mb] 0.5 K_sdr T_r^2
  unsprung_cg_height: 0.304           # m                   [ASSUMED] at the wheel centre, = rolling radius
  wheel_inertia: 1.7                  # kg m^2              [CR1 I_y_w] ("from internet forum for 235/65 R 17"; TNO tyre alone: 0.736)
  rolling_radius: 0.304               # m                   [TNO] MF6.x effective rolling radius at 2.2-4.0 kN
  slip_stiffness_front: 81244.0       # N per unit slip     [TNO] MF Kxk at the static front tyre load 3.79 kN
  slip_stiffness_rear: 41526.0        # N per unit slip     [TNO] Kxk at the static rear tyre load 2.22 kN
  cornering_scale_front: 1.153        # -                   [derived] scales a3 so that 2 C_alpha = 120,000 N/rad at static load (paper)
  cornering_scale_rear: 1.164         # -                   [derived] 2 C_alpha = 84,000 N/rad at static load (paper)
  relaxation_length_front: 0.381      # m                   [TNO] C_alpha / LATERAL_STIFFNESS = 60,000 / 157,632.5
  relaxation_length_rear: 0.266       # m                   [TNO] 42,000 / 157,632.5
  roll_steer_front: 0.0               # rad/rad             [ASSUMED] none published for this car
  roll_steer_rear: 0.0                # rad/rad             [ASSUMED]
  compliance_steer_front: 0.0         # rad/N               [ASSUMED] none published for this car
  compliance_steer_rear: 0.0          # rad/N               [ASSUMED]
  steering_ratio: 16.0                # -                   [ASSUMED] typical passenger car (16:1); the paper's 80 deg step is read as a steering-wheel angle
  max_road_wheel_angle: 0.91          # rad                 [CR1 steering.max]
  brake_torque_max_front: 2500.0      # N m                 [ASSUMED] sized above the dry-road lock torque (about 1.2 kN m at 3.8 kN static load)
  brake_torque_max_rear: 1200.0       # N m                 [ASSUMED] sized above the rear lock torque (about 0.7 kN m)
  rolling_resistance: 0.0             # -                   paper: none modelled (set e.g. 0.012 for a passenger tyre on asphalt)
  drag_area: 0.0                      # m^2                 paper: none modelled
