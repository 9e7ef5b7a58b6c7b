"""Accuracy of the plant's step against its size (README "Accuracy of the step").

Not a timing: the largest yaw-rate error of a run stepped at 2, 1, 0.5 and 0.25 ms against the
same run at 1/16 ms, for both longitudinal models, and the ratio of successive errors (2 for a
first-order scheme, 16 for a fourth-order one). Three manoeuvres of the sedan from 80 km/h:

- ``paper_step``: the paper's step, 80 deg at the steering wheel at 0.5 s (rise 0.1 s), speed
  held by the speed keeper, brakes 300 / 150 N m on FL / RL; 3 s;
- ``sine_with_dwell``: FMVSS 126's manoeuvre, 180 deg at the steering wheel from 0.5 s,
  coasting, no brakes; 3.5 s;
- ``constant_coast``: a constant 80 deg from 0.5 s, coasting, no brakes; 3 s.

``--steer-terms`` switches roll and compliance steer on (bench/plant_step.py's STEER_TERMS).
Usage: .venv/bin/python bench/step_accuracy.py [--steer-terms]      (about 25 s)
"""
from __future__ import annotations

import argparse
import math

from vsc_plant.driver import SteerInput
from vsc_plant.model import R
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.vehicle import load_preset

STEPS = (2e-3, 1e-3, 0.5e-3, 0.25e-3)
REFERENCE = 0.0625e-3
#: name -> (steering input, speed keeper, brake torques FL..RR [N m], duration [s])
MANOEUVRES = {
    'paper_step': (SteerInput(maneuver='step', amplitude=math.radians(80.0), start_time=0.5),
                   {'mode': 'hold', 'target_kmh': 80.0}, (300.0, 0.0, 150.0, 0.0), 3.0),
    'sine_with_dwell': (SteerInput(maneuver='sine_with_dwell', amplitude=math.radians(180.0),
                                   start_time=0.5),
                        {'mode': 'coast', 'target_kmh': 80.0}, (0.0, 0.0, 0.0, 0.0), 3.5),
    'constant_coast': (SteerInput(maneuver='constant', amplitude=math.radians(80.0),
                                  start_time=0.5),
                       {'mode': 'coast', 'target_kmh': 80.0}, (0.0, 0.0, 0.0, 0.0), 3.0),
}


def yaw_rates(dt: float, model: str, manoeuvre: str = 'paper_step',
              vehicle_overrides: dict | None = None, every: float = 0.01) -> list[float]:
    """Yaw rate every ``every`` seconds of ``manoeuvre`` stepped at ``dt``."""
    steer, speed, brake, seconds = MANOEUVRES[manoeuvre]
    # at 2 ms RK4 is unstable in the wheel spin below 3.27 m/s, so PlantSim refuses the
    # default 3 m/s slip floor there; these runs never come below 60 km/h
    floor = 3.5 if dt > 1.5e-3 else 3.0
    sim = PlantSim(load_preset('sedan', **(vehicle_overrides or {})),
                   SimConfig(dt=dt, longitudinal_model=model, min_slip_speed=floor), steer, speed)
    sim.set_brake(brake)
    per = round(every / dt)
    out = []
    for _ in range(round(seconds / every)):
        sim.advance(per)
        out.append(sim.state[R])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--steer-terms', action='store_true',
                    help='roll and compliance steer on (bench/plant_step.py STEER_TERMS)')
    args = ap.parse_args()
    overrides = None
    if args.steer_terms:
        from plant_step import STEER_TERMS
        overrides = STEER_TERMS
    for manoeuvre in MANOEUVRES:
        for model in ('linear', 'combined'):
            ref = yaw_rates(REFERENCE, model, manoeuvre, overrides)
            peak = max(abs(r) for r in ref)
            previous = None
            for dt in STEPS:
                err = max(abs(a - b) for a, b in
                          zip(yaw_rates(dt, model, manoeuvre, overrides), ref))
                ratio = f', x{previous / err:.1f} smaller' if previous else ''
                print(f'{manoeuvre:15s} {model:8s} dt {dt * 1e3:5.2f} ms: yaw-rate error '
                      f'{err:.2e} rad/s ({100 * err / peak:.3f} % of the peak {peak:.3f} rad/s)'
                      f'{ratio}', flush=True)
                previous = err


if __name__ == '__main__':
    main()
