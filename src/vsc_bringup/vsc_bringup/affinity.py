"""CPU affinity of a one-process run: the loop's threads on one CPU, its bag writer off it.

Why (measured on this project's 2-vCPU shared virtual machine, README "Performance"): the
loop is a chain of threads handing work to each other: rcl's timer, Fast DDS's threads, the
executor's. With every thread of the process on one CPU, those hand-overs are switches on
that CPU; spread over two, each may wake a thread on the other CPU, and waking an idle
virtual CPU goes through the hypervisor (an explanation that fits the numbers, not one
measured). Pinned, real-time runs at 1 kHz dropped a fifth as many ticks or fewer than
unpinned in five of six standalone pairs of 10 s runs, and about a third as many in a 60 s
``make bench`` run (with as many late answers there); lockstep runs were faster in three
standalone pairs and not in the bench run (README "Performance" has the numbers).

``vsc_run --cpu`` chooses (:func:`choose`): ``auto`` pins a real-time run in one process
(the case where latency is the point and one run has the machine) and nothing else, since
lockstep runs are often many at once (``vsc_evaluate``'s workers, a Monte Carlo batch) and
two of them pinned to one CPU would share it; ``none`` never pins; a CPU number pins any
one-process run to that CPU. :func:`pinned` applies it to every thread of this process for
the run and restores the previous affinities after, so a caller that runs many scenarios in
one process is not left pinned. Linux only (``os.sched_setaffinity``); elsewhere ``auto``
pins nothing and a CPU number is refused.
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Iterator

AUTO, NONE = 'auto', 'none'


def allowed_cpus() -> set[int]:
    """The CPUs this process may run on (all of them where affinity is not supported)."""
    if hasattr(os, 'sched_getaffinity'):
        return set(os.sched_getaffinity(0))
    return set(range(os.cpu_count() or 1))


def parse(text: str) -> str | int:
    """``auto``, ``none`` or a CPU number (for argparse); raises ValueError otherwise."""
    if text in (AUTO, NONE):
        return text
    cpu = int(text)
    if cpu < 0:
        raise ValueError(f'a CPU number is >= 0, got {cpu}')
    return cpu


def choose(spec: str | int, *, realtime: bool, processes: bool,
           allowed: set[int] | None = None) -> int | None:
    """The CPU to pin the run's loop to, or None (module docstring).

    ``auto``: the highest allowed CPU for a real-time run in one process when at least two
    CPUs are allowed (one is left for the bag writer and the rest of the machine; CPU 0 is
    often the one that serves most interrupts); None otherwise. A number: that CPU, for a
    one-process run; ValueError if it is not allowed, or with ``processes`` (each node is then
    a process of its own, which this does not place), or where the platform cannot pin
    (``auto`` pins nothing there).
    """
    allowed = allowed_cpus() if allowed is None else allowed
    if spec not in (AUTO, NONE) and processes:
        raise ValueError('--cpu N applies to the one-process loop, not to --processes')
    if spec == NONE:
        return None
    if not hasattr(os, 'sched_setaffinity'):
        if spec == AUTO:
            return None
        raise ValueError('this platform cannot pin threads (no os.sched_setaffinity)')
    if spec == AUTO:
        return max(allowed) if realtime and not processes and len(allowed) >= 2 else None
    if spec not in allowed:
        raise ValueError(f'CPU {spec} is not one this process may use '
                         f'({", ".join(map(str, sorted(allowed)))})')
    return int(spec)


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]                                  # the calling thread alone


@contextlib.contextmanager
def pinned(cpu: int | None) -> Iterator[set[int] | None]:
    """Every thread of this process on ``cpu`` inside (threads started inside inherit it);
    yields the other allowed CPUs, for helper processes (possibly none), or None when nothing
    was pinned (``cpu`` None, or the system refused). The affinities from before are restored
    after (threads started inside get the calling thread's)."""
    if cpu is None:
        yield None
        return
    before_all = allowed_cpus()
    saved: dict[int, set[int]] = {}
    refused = None
    try:
        for tid in _threads():
            try:
                saved[tid] = set(os.sched_getaffinity(tid))
                os.sched_setaffinity(tid, {cpu})
            except ProcessLookupError:              # the thread ended meanwhile
                saved.pop(tid, None)
    except OSError as err:
        refused = err
    except BaseException:
        _restore(saved)
        raise
    if refused is not None:
        _restore(saved)
        print(f'vsc_run: could not pin the loop to CPU {cpu} ({refused}); running unpinned',
              file=sys.stderr)
        yield None
        return
    try:
        yield before_all - {cpu}
    finally:
        _restore(saved, before_all)


def _restore(saved: dict[int, set[int]], others: set[int] | None = None) -> None:
    """Give each thread in ``saved`` its affinity back, and (``others`` given) every other
    thread of this process ``others``."""
    for tid in _threads():
        cpus = saved.get(tid, others)
        if cpus is not None:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(tid, cpus)
