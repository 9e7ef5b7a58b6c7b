"""Accuracy of the plant's step against its size (README "Accuracy of the step").

Not a timing: the largest yaw-rate error over 3 s of the paper's step (80 deg at the steering
wheel at 0.5 s, 80 km/h held by the speed keeper, brakes 300 / 150 N m on FL / RL), stepped at
2, 1, 0.5 and 0.25 ms, against the same run at 1/16 ms, for both longitudinal models; and the
ratio of successive errors (2 for a first-order scheme, 16 for a fourth-order one).
Usage: .venv/bin/python bench/step_accuracy.py      (about 7 s)
"""
from __future__ import annotations

import math

from vsc_plant.driver import SteerInput
from vsc_plant.model import R
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.vehicle import load_preset

STEPS = (2e-3, 1e-3, 0.5e-3, 0.25e-3)
REFERENCE = 0.0625e-3


def yaw_rates(dt: float, model: str, seconds: float = 3.0, every: float = 0.01) -> list[float]:
    sim = PlantSim(load_preset('sedan'), SimConfig(dt=dt, longitudinal_model=model),
                   SteerInput(maneuver='step', amplitude=math.radians(80.0), start_time=0.5),
                   {'mode': 'hold', 'target_kmh': 80.0})
    sim.set_brake((300.0, 0.0, 150.0, 0.0))
    per = round(every / dt)
    out = []
    for _ in range(round(seconds / every)):
        sim.advance(per)
        out.append(sim.state[R])
    return out


def main() -> None:
    for model in ('linear', 'combined'):
        ref = yaw_rates(REFERENCE, model)
        peak = max(abs(r) for r in ref)
        previous = None
        for dt in STEPS:
            err = max(abs(a - b) for a, b in zip(yaw_rates(dt, model), ref))
            ratio = f', x{previous / err:.1f} smaller' if previous else ''
            print(f'{model:8s} dt {dt * 1e3:5.2f} ms: yaw-rate error {err:.2e} rad/s '
                  f'({100 * err / peak:.2f} % of the peak {peak:.3f} rad/s){ratio}')
            previous = err


if __name__ == '__main__':
    main()
