"""Where a period of the real-time loop goes: a 1 kHz real-time run in one process (as
``vsc_run --mode realtime`` runs it, pinned by ``--cpu auto``) with a timer around the
plant's callbacks and the parts of its answer callback.

Per period, in order on the loop's CPU:

- ``tick``: the plant's timer callback (it publishes the state prepared on the last answer;
  after a late answer it also integrates the period and serializes the state);
- ``chain``: from the end of the tick to the start of the brake callback that answers the
  state it published (matched by stamp, late answers included): DDS, the executor, the
  controller's and the allocator's callbacks and their publishes;
- ``answer``: the plant's brake callback, which integrates the next period (``advance``),
  serializes its state (``state_messages``) and lets the recorder take and hand on what
  arrived (``poll``, ``vsc_run``'s after-answer hook); the three parts are timed inside it
  only (the recorder's own timer polls too, and a tick after a late answer integrates);
- ``busy``: from the start of a tick to the end of the answer to its state. Above one
  period, the next tick starts late (or its answer is late).

The spans are wall time: they include any time the loop's thread was not running (the
host's scheduling), which they cannot tell from work. The timers wrap the classes' methods
for the run (restored after); each adds well under a microsecond per call. ``make bench`` prints these as information; on its own::

    .venv/bin/python bench/realtime_budget.py [--seconds 10] [--backend python|numba]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from pathlib import Path
from typing import Iterator

from ceiling import quantiles_ms
from vsc_bringup import recorder as recorder_module
from vsc_bringup.dds import local_environment
from vsc_bringup.domains import own_domain_id
from vsc_bringup.run import run_scenario
from vsc_plant import node as plant_node
from vsc_plant import sim as plant_sim

#: the parts of the brake callback timed (class, method, figure): counted inside it only
#: (the recorder's timer polls too, and a tick integrates and serializes after a late answer)
PARTS = ((plant_sim.PlantSim, 'advance', 'advance'),
         (plant_node.PlantNode, 'state_messages', 'state_messages'),
         (recorder_module.Recorder, 'poll', 'poll'))


@contextlib.contextmanager
def _timed() -> Iterator[dict[str, list]]:
    """Wrap the plant's tick and brake callbacks and the PARTS for the run; yields figure ->
    list: ``tick`` (start, end, the stamp the tick published), ``answer`` (start, end, the
    stamp it applied; refused answers are left out), each part's durations [s]."""
    spans: dict[str, list] = {'tick': [], 'answer': [], **{name: [] for *_, name in PARTS}}
    clock = time.perf_counter
    inside = [False]                     # in a brake callback
    saved = []

    def replace(cls, method, make):
        orig = cls.__dict__[method]
        saved.append((cls, method, orig))
        setattr(cls, method, make(orig))

    def tick(orig):
        def call(self):
            before, start = self._awaiting, clock()
            orig(self)
            if self._awaiting != before:             # it published a state
                spans['tick'].append((start, clock(), self._awaiting))
        return call

    def answer(orig):
        def call(self, data):
            before, start = self._newest_stamp, clock()
            inside[0] = True
            try:
                orig(self, data)
            finally:
                inside[0] = False
            if self._newest_stamp != before:         # an answer applied
                spans['answer'].append((start, clock(), self._newest_stamp))
        return call

    def part(record):
        def make(orig):
            def call(self, *args):
                if not inside[0]:
                    return orig(self, *args)
                start = clock()
                try:
                    return orig(self, *args)
                finally:
                    record(clock() - start)
            return call
        return make

    replace(plant_node.PlantNode, '_on_realtime_tick', tick)
    replace(plant_node.PlantNode, '_on_brake', answer)
    for cls, method, name in PARTS:
        replace(cls, method, part(spans[name].append))
    try:
        yield spans
    finally:
        for cls, method, orig in saved:
            setattr(cls, method, orig)


def budget(seconds: float, domain_id: int, *extra: str) -> dict[str, dict[str, float]]:
    """Quantiles [ms] of each figure of the module docstring over a real-time run of
    ``seconds``, plus the run's late answers and dropped ticks (figure ``run``)."""
    with tempfile.TemporaryDirectory(prefix='vsc_budget_') as tmp, _timed() as spans:
        result = run_scenario(['--scenario', 'paper_step', '--gains', 'tuned', '--duration',
                               str(seconds), '--mode', 'realtime', '--bag',
                               str(Path(tmp) / 'bag'), '--progress', '0', '--domain-id',
                               str(domain_id), *extra])
    # each answer with the tick that published the state it answers (by stamp), late ones
    # included; a state never answered (or whose answer was refused) has no span
    published = {stamp: (start, end) for start, end, stamp in spans['tick']}
    chain, busy = [], []
    for start, end, stamp in spans['answer']:
        sent = published.get(stamp)
        if sent is not None:
            chain.append(start - sent[1])
            busy.append(end - sent[0])
    out = {'tick': quantiles_ms([end - start for start, end, _ in spans['tick']]),
           'answer': quantiles_ms([end - start for start, end, _ in spans['answer']]),
           'chain': quantiles_ms(chain), 'busy': quantiles_ms(busy),
           **{name: quantiles_ms(spans[name]) for *_, name in PARTS}}
    out['run'] = {'late_answers': result.late_answers, 'dropped_ticks': result.skipped_ticks,
                  'published': len(published), 'unanswered': len(published) - len(busy)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--backend', choices=('python', 'numba'), default='python')
    args = ap.parse_args()
    local_environment(os.environ)   # before the first participant (vsc_bringup.dds)
    own_domain_id()                 # ROS_DOMAIN_ID, else one claimed for this run
    res = budget(args.seconds, int(os.environ['ROS_DOMAIN_ID']), '--backend', args.backend)
    run = res.pop('run')
    for name in ('tick', 'chain', 'answer', 'advance', 'state_messages', 'poll', 'busy'):
        q = res[name]
        print(f"{name:15s} n {q['n']:6d}   p50 {q['p50']:.3f}   p90 {q['p90']:.3f}   "
              f"p99 {q['p99']:.3f} ms")
    print(f"{run['late_answers']} late answers, {run['dropped_ticks']} dropped ticks; "
          f"{run['unanswered']} of {run['published']} published states without an answer "
          "applied (no span)")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
