"""Instructions per plant step and per closed-loop step, counted by valgrind's callgrind.

Why: on the project's shared 2-core machines the same timing varies by 10-50 % from run to
run, so a change of a few percent cannot be seen in seconds. An instruction count does not
depend on what else the machine is doing: the same program with the same inputs gives the
same count to within a fraction of a percent (the DDS threads of the loop add a little of
their own). It is not a time (cache misses, branch mispredictions and system calls are not
in it), but it tells whether a change made the code do less.

Method: each figure is the difference between two runs of the same command that differ
only in the number of steps, divided by the difference in steps, so start-up (imports,
DDS discovery, compiling) cancels out. Only the process that runs the loop is counted, not
the bag writer's child.

- plant: ``PlantSim.advance`` on the paper scenario (as ``bench/plant_step.py``), Python
  backend, for the three tyre configurations;
- loop: ``vsc_run`` in one process, lockstep, 1 kHz control, recording (as the loop row of
  ``make bench``).

Usage: .venv/bin/python bench/instructions.py [--no-loop]   (skips itself without valgrind)
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
_COLLECTED = re.compile(r'^==(\d+)== Collected : (\d+)', re.M)
_COMMAND = re.compile(r'^==(\d+)== Command: ', re.M)

_PLANT = '''
import sys
sys.path.insert(0, {bench!r})
from plant_step import STEER_TERMS
import math
from vsc_plant.driver import SteerInput
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.vehicle import load_preset
car = load_preset('sedan', **(STEER_TERMS if {steer!r} else {{}}))
sim = PlantSim(car, SimConfig(longitudinal_model={model!r}),
               SteerInput(maneuver='step', amplitude=math.radians(80.0), start_time=0.0),
               {{'mode': 'hold', 'target_kmh': 80.0}})
sim.set_brake((300.0, 0.0, 150.0, 0.0))
sim.advance({steps})
'''

_LOOP = '''
import sys, tempfile
from vsc_bringup.run import run_scenario
res = run_scenario(['--scenario', 'paper_step', '--gains', 'tuned', '--duration', {seconds!r},
                    '--bag', tempfile.mkdtemp() + '/b', '--progress', '0',
                    '--domain-id', {domain!r}])
sys.exit(0 if res.completed else 3)
'''


def available() -> bool:
    return shutil.which('valgrind') is not None


def count(code: str) -> int:
    """Instructions of ``python -c code`` under callgrind (the first process only)."""
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / 'run.py'
        script.write_text(code)
        # --trace-children: the venv's interpreter re-executes itself once at start-up
        out = subprocess.run(['valgrind', '--tool=callgrind', '--trace-children=yes',
                              '--callgrind-out-file=/dev/null', sys.executable, str(script)],
                             capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f'callgrind run failed ({out.returncode}): {out.stderr[-2000:]}')
    first = int(_COMMAND.search(out.stderr).group(1))
    counts = {int(pid): int(n) for pid, n in _COLLECTED.findall(out.stderr)}
    return counts[first]


def per_step(make_code, short: int, long: int) -> float:
    return (count(make_code(long)) - count(make_code(short))) / (long - short)


def plant(model: str, steer: bool) -> float:
    return per_step(lambda n: _PLANT.format(bench=str(HERE), model=model, steer=steer, steps=n),
                    100, 300)


def loop(domain: int) -> float:
    return per_step(lambda ms: _LOOP.format(seconds=str(ms / 1000.0), domain=str(domain)),
                    300, 1300)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--no-loop', action='store_true', help='only the plant figures')
    args = ap.parse_args()
    if not available():
        print('valgrind not found: no instruction counts')
        return 0
    from vsc_bringup.dds import local_environment
    local_environment(os.environ)
    from vsc_bringup.domains import own_domain_id
    own_domain_id()   # ROS_DOMAIN_ID, else a domain claimed for this run
    result = {}
    for model, steer in (('linear', False), ('combined', False), ('combined', True)):
        name = f"plant step, python {model}{'+steer_terms' if steer else ''}"
        result[name] = plant(model, steer)
        print(f'{name:44s} {result[name]:12,.0f} instructions', flush=True)
    if not args.no_loop:
        name = 'loop step, 1 kHz lockstep, 1 process'
        result[name] = loop(int(os.environ['ROS_DOMAIN_ID']))
        print(f'{name:44s} {result[name]:12,.0f} instructions', flush=True)
    print(json.dumps({'instructions': result}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
