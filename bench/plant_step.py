"""Cost of one 1 ms RK4 step of the 8-DOF plant (issue 2; issue 7 target: <= 40 us).

Runs the paper's scenario (sedan, 80 km/h, 80 deg step steer, brake torques on two wheels)
through PlantSim.advance, driver and speed keeper included, with the MF94 tyres, lateral
relaxation and the roll/compliance steer terms, for both longitudinal models ('linear': paper
eq. 6, saturated; 'combined': MF94 combined slip, vsc_plant.tyre.combined_at), and reports
microseconds per step, best of several repeats (the machine is shared and noisy: compare only
figures from one run). The sedan preset's roll steer and compliance steer coefficients are
0, so those terms are evaluated with zero gains (the compliance steer's pure-slip Fy is then
skipped in the combined model); the third figure switches them on (STEER_TERMS).
Each figure for both backends of the step: 'python' (the default, the reference) and 'numba'
(vsc_plant.compiled, the same results bit for bit; compiled before the timing starts).
The ratio to the same model written with numpy arrays: bench/plant_numpy.py.
Usage: .venv/bin/python bench/plant_step.py [--steps N] [--repeats N]
"""
from __future__ import annotations

import argparse
import json
import math
import time

from vsc_plant.driver import SteerInput
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.vehicle import load_preset


#: Roll steer and compliance steer are 0 in the shipped presets (no published values for the
#: cars, see the vehicle YAML files); these gains of the usual size (0.1 deg/kN, 0.1 rad/rad)
#: switch their terms on for the "all features on" figure. Timing only: not a vehicle.
STEER_TERMS = dict(compliance_steer_front=1.8e-6, compliance_steer_rear=-0.9e-6,
                   roll_steer_front=-0.1, roll_steer_rear=0.06)


def measure(model: str, steps: int, repeats: int, steer_terms: bool = False,
            backend: str = 'python') -> float:
    """Best-of-``repeats`` us per RK4 step of the paper scenario; ``steer_terms`` switches
    roll and compliance steer on (:data:`STEER_TERMS`); ``backend`` as the plant's."""
    best = math.inf
    car = load_preset('sedan', **(STEER_TERMS if steer_terms else {}))
    for _ in range(repeats):
        sim = PlantSim(car, SimConfig(longitudinal_model=model, backend=backend),
                       SteerInput(maneuver='step', amplitude=math.radians(80.0), start_time=0.0),
                       {'mode': 'hold', 'target_kmh': 80.0})
        sim.set_brake((300.0, 0.0, 150.0, 0.0))
        t0 = time.perf_counter()
        sim.advance(steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--steps', type=int, default=3000)
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()
    result = {}
    for backend in ('python', 'numba'):
        for m, steer in (('linear', False), ('combined', False), ('combined', True)):
            name = f"{backend} {m}{'+steer_terms' if steer else ''}"
            result[name] = measure(m, args.steps, args.repeats, steer, backend)
    for m, us in result.items():
        print(f'plant RK4 step ({m:28s}): {us:6.1f} us/step '
              f'({1e3 / us:5.1f}x real time at dt = 1 ms)')
    print(json.dumps({'plant_step_us': result}))


if __name__ == '__main__':
    main()
