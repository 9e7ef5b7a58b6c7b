"""Parameter specifications shared by the pure cores and the ROS nodes (no rclpy here).

A :class:`ParamSpec` names one scalar parameter: its default, unit, admissible range or
choices, and a description. The cores validate their frozen dataclasses against these specs,
and the nodes turn the same specs into ROS parameter descriptors
(:mod:`vsc_plant.ros_common`), so a range is written once and enforced in both places.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Iterable, Mapping, Sequence


class ParameterError(ValueError):
    """A parameter value was refused; the message names the parameter and the reason."""


@dataclass(frozen=True)
class ParamSpec:
    """One scalar parameter.

    ``lo``/``hi`` bound floats and integers (inclusive unless ``lo_open``/``hi_open``);
    ``choices`` restricts strings. ``unit`` is an SI unit string ('' for dimensionless).
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None

    @property
    def kind(self) -> type:
        """The Python type of the parameter (bool, int, float or str), from its default."""
        return type(self.default)

    def range_text(self) -> str:
        """A human-readable admissible range, for messages and the README."""
        if self.choices is not None:
            return 'one of ' + ', '.join(self.choices)
        if self.lo is None and self.hi is None:
            return 'any finite value' if self.kind is float else 'any'
        left = '(' if self.lo_open else '['
        right = ')' if self.hi_open else ']'
        lo = '-inf' if self.lo is None else f'{self.lo:g}'
        hi = 'inf' if self.hi is None else f'{self.hi:g}'
        return f'{left}{lo}, {hi}{right}'

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to the spec's type, or raise :class:`ParameterError`."""
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f'parameter {self.name!r}: expected true/false, got {value!r}')
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ParameterError(f'parameter {self.name!r}: expected a string, got {value!r}')
            if self.choices is not None and value not in self.choices:
                raise ParameterError(
                    f'parameter {self.name!r}: {value!r} is not {self.range_text()}')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'parameter {self.name!r}: expected a number, got {value!r}'
                                 + _yaml_hint(value))
        if kind is int:
            if not float(value).is_integer():
                raise ParameterError(f'parameter {self.name!r}: expected an integer, got {value!r}')
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f'parameter {self.name!r}: {value!r} is not finite')
        bad_lo = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        bad_hi = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if bad_lo or bad_hi:
            unit = f' {self.unit}' if self.unit else ''
            raise ParameterError(
                f'parameter {self.name!r}: {value!r}{unit} is outside {self.range_text()}'
                f' ({self.description})')
        return value


def spec_table(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """Index specs by name, refusing duplicates (a programming error)."""
    table: dict[str, ParamSpec] = {}
    for spec in specs:
        if spec.name in table:
            raise ValueError(f'duplicate parameter spec {spec.name!r}')
        table[spec.name] = spec
    return table


def check_all(specs: Sequence[ParamSpec], values: Mapping[str, Any],
              prefix: str = '') -> dict[str, Any]:
    """Check every spec's value in ``values`` (missing ones take the default).

    Unknown keys are refused too: a misspelt parameter in a YAML file must not be ignored.
    ``prefix`` is prepended to names in messages (for example ``'vehicle.'``).
    """
    table = spec_table(specs)
    unknown = sorted(set(values) - set(table))
    if unknown:
        raise ParameterError(f'unknown parameter(s) {", ".join(prefix + k for k in unknown)}')
    out: dict[str, Any] = {}
    for name, spec in table.items():
        value = values.get(name, spec.default)
        try:
            out[name] = spec.check(value)
        except ParameterError as err:
            raise ParameterError(str(err).replace(repr(spec.name), repr(prefix + spec.name), 1))
    return out


def dataclass_specs_match(cls: type, specs: Sequence[ParamSpec]) -> None:
    """Raise if a dataclass's fields and a spec list disagree (used by tests and at import)."""
    names = [f.name for f in fields(cls)]
    spec_names = [s.name for s in specs]
    if sorted(names) != sorted(spec_names):
        missing = sorted(set(names) ^ set(spec_names))
        raise ValueError(f'{cls.__name__} fields and specs differ: {missing}')


def _yaml_hint(value: Any) -> str:
    """Why a number may have come as text: YAML 1.1, which ``ros2 param set`` and rclpy's
    parameter parsing use, reads ``2e5`` (no dot, no sign) as a string."""
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return ''
        return (f' (text: YAML reads {value} as a string; write it with a dot and a signed '
                f'exponent, e.g. {number:.1e}, or as {number!r})'.replace('e+0', 'e+')
                .replace('e-0', 'e-'))
    return ''

