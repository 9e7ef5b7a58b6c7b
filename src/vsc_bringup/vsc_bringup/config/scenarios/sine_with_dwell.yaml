# Scenario "sine_with_dwell": one FMVSS 126 (49 CFR 571.126) S7.9.1 manoeuvre: coasting from
# 80 km/h, 0.7 Hz sine with a 500 ms dwell at the second peak. The amplitude here (180 deg of
# steering-wheel angle) is one run of the series; the full series (1.5 A to 6.5 A or 270 deg,
# both directions) is run by the evaluation job. Tyres with combined slip, since the test
# brakes at the limit.
/**:
  ros__parameters:
    duration: 5.0
    mu: 1.0
    longitudinal_model: combined
    vehicle:
      preset: sedan
    steer:
      maneuver: sine_with_dwell
      amplitude_deg: 180.0
      start_time: 1.0
      frequency: 0.7
      dwell: 0.5
    speed:
      mode: coast
      target_kmh: 80.0
    controller:
      type: lyapunov
      preset: tuned
