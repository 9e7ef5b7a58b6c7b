# Scenario "slowly_increasing_steer": FMVSS 126 S7.6 (characterisation): 80 km/h held,
# steering-wheel angle rising at 13.5 deg/s, passive car (the test characterises the vehicle).
/**:
  ros__parameters:
    duration: 12.0
    mu: 1.0
    longitudinal_model: combined
    vehicle:
      preset: sedan
    steer:
      maneuver: slow_increase
      amplitude_deg: 135.0
      start_time: 1.0
      rate_deg_s: 13.5
    speed:
      mode: hold
      target_kmh: 80.0
    controller:
      type: none
