"""ROS domain ids for this project's own runs on one machine, each held by a lock file.

DDS participants on one domain find each other, so two runs on one domain answer each other's
messages: a test's plant and a benchmark's controller make one confused loop. Every run of
this project that picks a domain for itself (each test, ``make bench``, ``make soak``, the
evaluation's workers) takes one with :func:`claim`: the first id in 1..100 that no other such
run holds, held by an exclusive ``flock`` on ``<tmp>/vsc_ros_domains/<id>.lock`` until the run
releases it or its process ends (the kernel drops the lock of a process that dies, so a
killed run leaves no stale claim). A domain you give ``vsc_run`` (``ROS_DOMAIN_ID``,
``--domain-id``) is used as given, and held with :func:`hold` while it runs, so that the runs
that claim ids skip it; if another run holds it, ``vsc_run`` says so and goes on.

A process that claims an id for its children writes it to ``VSC_DOMAIN_CLAIMED`` in their
environment (:data:`CLAIMED_ENV`), so that they do not try to take the lock it holds.

Ids stop at 100: Fast DDS puts domain d on UDP ports 7400 + 250 d + ..., and ROS 2's guide
to domain ids names 0-101 as the ids whose ports stay out of Linux's ephemeral range.
Domain 0, DDS's default and so the domain of anything started without a domain, is never
claimed.
"""
from __future__ import annotations

import fcntl
import os
import tempfile
import weakref
from pathlib import Path
from typing import IO, MutableMapping

#: The ids :func:`claim` hands out.
FIRST, LAST = 1, 100
#: The largest id there is: Fast DDS's port for domain 233 would pass 65535 (7400 + 250 d).
MAX_ID = 232


def parse_id(text: str, count: int = 1) -> int:
    """The domain id ``text`` names, checked to leave room for ``count`` ids from it (a run's
    ``--domain-id``, the evaluation's workers); ValueError with the reason otherwise."""
    try:
        first = int(str(text).strip())
    except ValueError:
        raise ValueError(f'{text!r} is not a ROS domain id (0-{MAX_ID})') from None
    if not 0 <= first <= MAX_ID + 1 - count:
        span = f'ids {first}-{first + count - 1}' if count > 1 else f'id {first}'
        raise ValueError(f'ROS domain {span} outside 0-{MAX_ID}')
    return first
#: Where the lock files live (one per id; they stay, only their locks come and go).
LOCK_DIR = Path(tempfile.gettempdir()) / 'vsc_ros_domains'
#: The environment variable that names an id a parent process holds for its children.
CLAIMED_ENV = 'VSC_DOMAIN_CLAIMED'

_for_process: list['Domain'] = []      # claims kept for this process's life (own_domain_id)
# the lock files this process holds: a claim dropped unreleased closes its file (and so drops
# its lock) when it is collected, and its weak reference here dies with it
_held_here: dict[Path, weakref.ref] = {}


class Domain:
    """A claimed domain id: ``id``; :meth:`release` (or leaving a ``with`` block) frees it."""

    def __init__(self, domain_id: int, lock: IO[str] | None) -> None:
        self.id = domain_id
        self._lock = lock               # None: held by someone else for us (see hold)
        self._path = _lock_path(domain_id)
        if lock is not None:
            _held_here[self._path] = weakref.ref(self)

    def release(self) -> None:
        """Free the id for other runs (closing the file drops its lock)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None
            _held_here.pop(self._path, None)

    def __enter__(self) -> 'Domain':
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __repr__(self) -> str:
        return f'Domain({self.id})'


def claim(start: int | None = None) -> Domain:
    """The first id from ``start`` on (default: from this process's id, so that runs started
    together do not all try the same ids first; wrapping after :data:`LAST`) that no other
    run holds. Raises RuntimeError when all are taken."""
    span = LAST - FIRST + 1
    first = (os.getpid() if start is None else start - FIRST) % span
    for k in range(span):
        domain_id = FIRST + (first + k) % span
        if _held(domain_id):
            continue
        lock = _lock(domain_id)
        if lock is not None:
            return Domain(domain_id, lock)
    raise RuntimeError(f'no free ROS domain id in {FIRST}..{LAST}: every one is held by a '
                       f'run of this project (lock files in {LOCK_DIR})')


def hold(domain_id: int, env: MutableMapping[str, str] = os.environ) -> Domain | None:
    """Hold a domain id that was given, not chosen here: the claim (release it when done),
    or None if another run holds it. An id this process holds already, or that a parent
    named in ``VSC_DOMAIN_CLAIMED``, is held for it: the claim returned does nothing."""
    if _held(domain_id) or env.get(CLAIMED_ENV, '').strip() == str(domain_id):
        return Domain(domain_id, None)
    lock = _lock(domain_id)
    return None if lock is None else Domain(domain_id, lock)


def _lock_path(domain_id: int) -> Path:
    return LOCK_DIR / f'{domain_id}.lock'


def _held(domain_id: int) -> bool:
    """Whether this process holds the lock of ``domain_id`` (in the current LOCK_DIR)."""
    ref = _held_here.get(_lock_path(domain_id))
    return ref is not None and ref() is not None


def _lock(domain_id: int) -> IO[str] | None:
    """The open lock file of ``domain_id``, locked; None if another process holds it."""
    LOCK_DIR.mkdir(exist_ok=True)
    f = open(_lock_path(domain_id), 'w')  # noqa: SIM115 - held while claimed
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def own_domain_id(env: MutableMapping[str, str] = os.environ) -> int:
    """The domain of a run that needs one of its own: ``ROS_DOMAIN_ID`` if set in ``env``,
    else an id claimed for the rest of this process and written to ``env`` (as
    ``ROS_DOMAIN_ID`` and ``VSC_DOMAIN_CLAIMED``, so that the run's child processes use it
    and know it is held)."""
    given = env.get('ROS_DOMAIN_ID', '').strip()
    if given:
        return int(given)
    domain = claim()
    _for_process.append(domain)
    env['ROS_DOMAIN_ID'] = env[CLAIMED_ENV] = str(domain.id)
    return domain.id
