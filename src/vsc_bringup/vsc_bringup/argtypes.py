"""argparse types of the bring-up tools' flags: a value outside its range is a usage error
(status 2, the flag named) before anything runs, not a traceback or a run that cannot end."""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Callable

from vsc_bringup import domains


def _number(kind: type, text: str) -> float:
    try:
        value = kind(text)
    except ValueError:
        what = 'an integer' if kind is int else 'a number'
        raise argparse.ArgumentTypeError(f'{text!r} is not {what}') from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not finite')
    return value


def at_least(low: float, kind: type = float, *, strict: bool = False) -> Callable[[str], float]:
    """A number >= ``low`` (> ``low`` if ``strict``)."""
    def parse(text: str) -> float:
        value = _number(kind, text)
        if value < low or (strict and value == low):
            relation = '>' if strict else '>='
            raise argparse.ArgumentTypeError(f'{value:g} must be {relation} {low:g}')
        return value
    return parse


def probability(text: str) -> float:
    value = _number(float, text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f'{value:g} is not a probability (0-1)')
    return value


def domain_id(text: str) -> int:
    try:
        return domains.parse_id(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def new_file(text: str) -> Path:
    """A file to write at the end of a run: its folder must exist (checked now, so that a
    typo does not cost the run, or read as the run's verdict)."""
    path = Path(text)
    folder = path.parent if str(path.parent) else Path('.')
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: folder {folder} does not exist')
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text} is a folder')
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f'{text}: not writable')
    return path
