"""Magic Formula 1994 tyre model (Pacejka '94 / MSC Adams PAC94): pure and combined slip.

Pure core, no rclpy. Public functions take SI units (rad, N, slip ratio as a fraction) and
return N and N m; inside, the '94 formulas work in kN, degrees and percent, as the coefficient
sets require (docs/ARCHITECTURE.md).

Pure slip (Pacejka & Bakker 1993; formula table of shared/reference/README.md, which follows the
MSC Adams "Using the Pacejka '94 tire model" page, edy.es "Pacejka '94 parameters explained" and
OpenTire/OpenTirePython-devel ``src/TireModel/P94``). Every channel is the same curve

    y(s) = D sin(C atan(B x - E (B x - atan(B x)))) + Sv,   x = s + Sh,   B = BCD / (C D),

with s the slip angle [deg] for Fy and Mz and the longitudinal slip [%] for Fx. At zero camber
(gamma = 0) the factors are, Fz in kN:

    Fy:  C = a0,  D = Fz (a1 Fz + a2),          BCD = a3 sin(2 atan(Fz/a4)),
         E = (a6 Fz + a7)(1 - a17 sgn x),        Sh = a8 Fz + a9,       Sv = a11 Fz + a12
    Mz:  C = c0,  D = c1 Fz^2 + c2 Fz,           BCD = (c3 Fz^2 + c4 Fz) exp(-c5 Fz),
         E = (c7 Fz^2 + c8 Fz + c9)(1 - c20 sgn x), Sh = c11 Fz + c12,  Sv = c14 Fz + c15
    Fx:  C = b0,  D = b1 Fz^2 + b2 Fz,           BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz),
         E = (b6 Fz^2 + b7 Fz + b8)(1 - b13 sgn x), Sh = b9 Fz + b10,   Sv = b11 Fz + b12

Pitfalls the reference notes, and what this module does:

- The sgn(x) factor belongs inside E, multiplying only the asymmetry coefficient (a17, c20, b13);
  E multiplies only (B x - atan(B x)). Some implementations multiply the whole E by sgn(x),
  which breaks the odd symmetry of a symmetric tyre.
- Mz: Sh = c11 Fz + c12 (+ c13 gamma); one public implementation has c11*gamma, a typo.
  Sv = c14 Fz + c15 here, as in the reference table (another implementation has
  c14 Fz^2 + c15 Fz; with the shipped set both are zero).
- Camber is zero everywhere in this stack. The camber coefficients (a5, a10, a13..a16; c6, c10,
  c13, c16..c19) are loaded and validated but never evaluated: at gamma = 0 every camber factor
  is exactly 1 and every camber term exactly 0, so leaving them out of the hot path changes no
  result. a17, c20 and b13 are NOT camber terms (curvature asymmetry) and are evaluated.
- The slip angle enters in degrees, alpha_deg = alpha * 180/pi, as PAC94 defines it (MF6.x uses
  tan(alpha) instead; the two differ by 2.3 % at 15 deg).

Signs (ISO 8855 / REP-103, this repo's convention): the coefficient set must be written with
Fy > 0 for alpha > 0, Mz restoring (opposite sign to Fy at small slip, so D and BCD of Mz are
negative) and Fx > 0 for kappa > 0; :class:`Tyre` refuses a set that is not (for instance one
written in the SAE axes of Adams, where Fy is positive to the right).

Scaling. ``cornering_scale`` multiplies a3 (the cornering stiffness, lambda_Ky of MF-Tyre).
``mu`` scales the peak factors D (and the vertical shifts Sv) of Fy, Fx and Mz but not BCD: the
zero-slip stiffnesses do not depend on road friction (brush model, Pacejka 2005 ch. 3), and
B = BCD/(C D) grows as D shrinks, so the curve keeps its initial slope and saturates earlier. With
zero shifts this is exactly the similarity rule F(s; mu) = mu F(s/mu; 1). Adams PAC94 makes the
same split with separate scaling factors on D and on BCD (DLON and BCDLON for Fx, for instance).
Applying mu to Mz as well is a choice of this module (on ice the aligning moment must not stay
at its dry-road size); in MF-Tyre 2002, Mz = -t Fy + Mzr follows friction through Fy and the
residual torque.

Combined slip: see :meth:`Tyre.combined`.

Cost (HOT PATH: 4 tyres x 4 RK4 stages x 1000 steps per simulated second): everything that
depends only on the coefficients and the scaling factors is folded at construction. The plant
holds each wheel's load over an RK4 step, so it takes the load-dependent factors once per wheel
and step (:meth:`Tyre.at_load`) and evaluates the curves at them in every stage
(:func:`fy0_at`, :func:`fy0_mz0_at`, :func:`linear_fx_at`, :func:`combined_at`: plain float
arithmetic and math-module calls, the curve written out in each body). The readable
:meth:`Tyre.fy0`, :meth:`Tyre.mz0`, :meth:`Tyre.linear_fx` and :meth:`Tyre.combined` are their
references, and the tests hold the two bit-identical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Union

import yaml

from vsc_plant.paramspec import ParameterError, ParamSpec

_sin = math.sin
_atan = math.atan
_atan2 = math.atan2
_tan = math.tan
_exp = math.exp
_hypot = math.hypot

DEG_PER_RAD = 180.0 / math.pi   # slip angle rad -> deg (PAC94 input unit)
PERCENT_PER_UNIT = 100.0        # slip ratio fraction -> % (PAC94 input unit)
KN_PER_N = 1.0e-3               # load N -> kN (PAC94 input unit)

# Combined-slip guards (see Tyre.combined). Slip magnitudes below _SLIP_FLOOR are treated as
# _SLIP_FLOOR in the direction cosines (they are 0/0 at zero slip); the force there is still
# linear in the slips, so the floor changes no result by more than ~1e-24 N.
_SLIP_FLOOR = 1.0e-12
# Driving branch: the equivalent pure slip kappa_eq = sigma/(1 - sigma) is singular at sigma = 1
# (reachable only with traction and |alpha| > ~45 deg); 1 - sigma is floored at this value, which
# caps kappa_eq at ~1000 (10^5 %), far beyond the saturation of any Fx curve.
_DRIVE_SIGMA_FLOOR = 1.0e-3

# Load at which Tyre checks the sign convention of a set: FNOMIN of the source file [kN].
_SIGN_CHECK_LOAD_KN = 4.0


# --------------------------------------------------------------------------------------------
# Coefficients
# --------------------------------------------------------------------------------------------

def _specs(rows: tuple[tuple[str, str, str, bool], ...]) -> tuple[ParamSpec, ...]:
    """ParamSpecs from (name, unit, description, must_be_positive) rows; default 0.0 (unused:
    a missing coefficient is refused, never defaulted)."""
    return tuple(ParamSpec(name, 0.0, desc, unit, lo=0.0 if pos else None, lo_open=pos)
                 for name, unit, desc, pos in rows)


LATERAL_SPECS: tuple[ParamSpec, ...] = _specs((
    ('a0', '-', 'Fy shape factor C', True),
    ('a1', 'N/kN^2', 'Fy peak D, load dependence: D = Fz (a1 Fz + a2)', False),
    ('a2', 'N/kN', 'Fy peak D, friction part', False),
    ('a3', 'N/deg', 'Fy stiffness BCD = a3 sin(2 atan(Fz/a4)): maximum over load', False),
    ('a4', 'kN', 'Fy stiffness: load at which BCD is largest', True),
    ('a5', '1/deg', 'Fy camber on BCD (unused, gamma = 0)', False),
    ('a6', '1/kN', 'Fy curvature E, load term', False),
    ('a7', '-', 'Fy curvature E, constant', False),
    ('a8', 'deg/kN', 'Fy horizontal shift Sh, load term', False),
    ('a9', 'deg', 'Fy horizontal shift Sh, constant', False),
    ('a10', '-', 'Fy camber on Sh (unused, gamma = 0)', False),
    ('a11', 'N/kN', 'Fy vertical shift Sv, load term', False),
    ('a12', 'N', 'Fy vertical shift Sv, constant', False),
    ('a13', 'N/(kN^2 deg)', 'Fy camber on Sv (unused, gamma = 0)', False),
    ('a14', 'N/(kN deg)', 'Fy camber on Sv (unused, gamma = 0)', False),
    ('a15', '1/deg^2', 'Fy camber on D (unused, gamma = 0)', False),
    ('a16', '1/deg', 'Fy camber on the E asymmetry (unused, gamma = 0)', False),
    ('a17', '-', 'Fy curvature asymmetry: E (1 - a17 sgn x)', False),
))

ALIGNING_SPECS: tuple[ParamSpec, ...] = _specs((
    ('c0', '-', 'Mz shape factor C', True),
    ('c1', 'N m/kN^2', 'Mz peak D = c1 Fz^2 + c2 Fz, Fz^2 term', False),
    ('c2', 'N m/kN', 'Mz peak D, Fz term', False),
    ('c3', 'N m/(deg kN^2)', 'Mz stiffness BCD = (c3 Fz^2 + c4 Fz) exp(-c5 Fz), Fz^2 term', False),
    ('c4', 'N m/(deg kN)', 'Mz stiffness BCD, Fz term', False),
    ('c5', '1/kN', 'Mz stiffness BCD, exponential load decay', False),
    ('c6', '1/deg', 'Mz camber on BCD (unused, gamma = 0)', False),
    ('c7', '1/kN^2', 'Mz curvature E, Fz^2 term', False),
    ('c8', '1/kN', 'Mz curvature E, Fz term', False),
    ('c9', '-', 'Mz curvature E, constant', False),
    ('c10', '1/deg', 'Mz camber on E (unused, gamma = 0)', False),
    ('c11', 'deg/kN', 'Mz horizontal shift Sh = c11 Fz + c12, load term', False),
    ('c12', 'deg', 'Mz horizontal shift Sh, constant', False),
    ('c13', '-', 'Mz camber on Sh (unused, gamma = 0)', False),
    ('c14', 'N m/kN', 'Mz vertical shift Sv = c14 Fz + c15, load term', False),
    ('c15', 'N m', 'Mz vertical shift Sv, constant', False),
    ('c16', 'N m/(kN^2 deg)', 'Mz camber on Sv (unused, gamma = 0)', False),
    ('c17', 'N m/(kN deg)', 'Mz camber on Sv (unused, gamma = 0)', False),
    ('c18', '1/deg^2', 'Mz camber on D (unused, gamma = 0)', False),
    ('c19', '1/deg', 'Mz camber on the E asymmetry (unused, gamma = 0)', False),
    ('c20', '-', 'Mz curvature asymmetry: E (1 - c20 sgn x)', False),
))

LONGITUDINAL_SPECS: tuple[ParamSpec, ...] = _specs((
    ('b0', '-', 'Fx shape factor C', True),
    ('b1', 'N/kN^2', 'Fx peak D = b1 Fz^2 + b2 Fz, Fz^2 term', False),
    ('b2', 'N/kN', 'Fx peak D, Fz term', False),
    ('b3', 'N/(% kN^2)', 'Fx stiffness BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz), Fz^2 term', False),
    ('b4', 'N/(% kN)', 'Fx stiffness BCD, Fz term', False),
    ('b5', '1/kN', 'Fx stiffness BCD, exponential load decay', False),
    ('b6', '1/kN^2', 'Fx curvature E, Fz^2 term', False),
    ('b7', '1/kN', 'Fx curvature E, Fz term', False),
    ('b8', '-', 'Fx curvature E, constant', False),
    ('b9', '%/kN', 'Fx horizontal shift Sh = b9 Fz + b10, load term', False),
    ('b10', '%', 'Fx horizontal shift Sh, constant', False),
    ('b11', 'N/kN', 'Fx vertical shift Sv = b11 Fz + b12, load term', False),
    ('b12', 'N', 'Fx vertical shift Sv, constant', False),
    ('b13', '-', 'Fx curvature asymmetry: E (1 - b13 sgn x)', False),
))

#: YAML section name -> the specs of its coefficients.
SECTIONS: dict[str, tuple[ParamSpec, ...]] = {
    'lateral': LATERAL_SPECS,
    'aligning': ALIGNING_SPECS,
    'longitudinal': LONGITUDINAL_SPECS,
}
_SECTION_OF: dict[str, str] = {s.name: sec for sec, specs in SECTIONS.items() for s in specs}


@dataclass(frozen=True)
class MF94Coefficients:
    """One Pacejka '94 coefficient set: Fy a0..a17, Mz c0..c20, Fx b0..b13 (PAC94 units: Fz in
    kN, slip angle in deg, longitudinal slip in %; see :data:`LATERAL_SPECS` and siblings for
    the meaning and unit of each). Values are validated on construction: every coefficient a
    finite number, the shape factors a0, c0, b0 and the load a4 positive; a refusal raises
    :class:`ParameterError` naming the coefficient (``lateral.a3`` etc.).
    """

    a0: float
    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    a6: float
    a7: float
    a8: float
    a9: float
    a10: float
    a11: float
    a12: float
    a13: float
    a14: float
    a15: float
    a16: float
    a17: float
    c0: float
    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    c6: float
    c7: float
    c8: float
    c9: float
    c10: float
    c11: float
    c12: float
    c13: float
    c14: float
    c15: float
    c16: float
    c17: float
    c18: float
    c19: float
    c20: float
    b0: float
    b1: float
    b2: float
    b3: float
    b4: float
    b5: float
    b6: float
    b7: float
    b8: float
    b9: float
    b10: float
    b11: float
    b12: float
    b13: float
    name: str = field(default='unnamed', compare=False)

    def __post_init__(self) -> None:
        for section, specs in SECTIONS.items():
            for spec in specs:
                try:
                    value = spec.check(getattr(self, spec.name))
                except ParameterError as err:
                    raise ParameterError(
                        f'tyre set {self.name!r}: '
                        + str(err).replace(repr(spec.name), repr(f'{section}.{spec.name}'), 1)
                    ) from None
                object.__setattr__(self, spec.name, value)   # ints from YAML -> float

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], name: str = 'unnamed') -> 'MF94Coefficients':
        """Build a set from ``{'lateral': {...}, 'aligning': {...}, 'longitudinal': {...}}``
        (optionally ``'name'``), refusing unknown and missing keys by name."""
        if not isinstance(data, Mapping):
            raise ParameterError(f'tyre set {name!r}: expected a mapping of sections, '
                                 f'got {type(data).__name__}')
        name = data.get('name', name)
        if not isinstance(name, str):
            raise ParameterError(f'tyre set: name must be a string, got {name!r}')
        unknown = sorted(set(data) - set(SECTIONS) - {'name'})
        if unknown:
            raise ParameterError(f'tyre set {name!r}: unknown section(s) {", ".join(unknown)} '
                                 f'(expected {", ".join(SECTIONS)})')
        values: dict[str, Any] = {}
        for section, specs in SECTIONS.items():
            if section not in data:
                raise ParameterError(f'tyre set {name!r}: missing section {section!r}')
            block = data[section]
            if not isinstance(block, Mapping):
                raise ParameterError(f'tyre set {name!r}: section {section!r} must be a mapping '
                                     f'of coefficients, got {type(block).__name__}')
            expected = [s.name for s in specs]
            bad = sorted((str(k) for k in set(block) - set(expected)), key=_coefficient_order)
            if bad:
                hint = _misplaced_hint(bad, section)
                raise ParameterError(
                    f'tyre set {name!r}: unknown coefficient(s) '
                    + ', '.join(f'{section}.{k}' for k in bad) + (f' ({hint})' if hint else ''))
            missing = [k for k in expected if k not in block]
            if missing:
                raise ParameterError(f'tyre set {name!r}: missing coefficient(s) '
                                     + ', '.join(f'{section}.{k}' for k in missing))
            values.update(block)
        return cls(name=name, **values)


def _coefficient_order(key: str) -> tuple[str, int]:
    """Sort a0, a2, a10 numerically (for messages)."""
    head, tail = key[:1], key[1:]
    return (head, int(tail)) if tail.isdigit() else (key, -1)


def _misplaced_hint(keys: list[str], section: str) -> str:
    """'a3 belongs in lateral' for a coefficient put in the wrong section."""
    hints = [f'{k} belongs in {_SECTION_OF[k]}' for k in keys
             if k in _SECTION_OF and _SECTION_OF[k] != section]
    return '; '.join(hints)


class _UniqueKeyLoader(yaml.SafeLoader):
    """A SafeLoader that refuses duplicate keys (plain PyYAML keeps the last one silently)."""


def _construct_unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode,
                              deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ParameterError(f'duplicate key {key!r} at line {key_node.start_mark.line + 1}')
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_unique_mapping)

#: Name of the set shipped with the package (config/tyre_<name>.yaml).
DEFAULT_TYRE_SET = 'tno_205_60R15'


def shipped_tyre_sets() -> list[str]:
    """Names of the tyre sets shipped in ``vsc_plant/config`` (files ``tyre_<name>.yaml``)."""
    config = resources.files('vsc_plant') / 'config'
    return sorted(p.name[len('tyre_'):-len('.yaml')] for p in config.iterdir()
                  if p.name.startswith('tyre_') and p.name.endswith('.yaml'))


def load_tyre_set(path_or_name: Union[str, Path] = DEFAULT_TYRE_SET) -> MF94Coefficients:
    """Load a coefficient set from a YAML file, or by the name of a shipped set.

    A :class:`~pathlib.Path`, or a string that ends in ``.yaml``/``.yml`` or contains a path
    separator, is read as a file; any other string names ``vsc_plant/config/tyre_<name>.yaml``
    (found with :mod:`importlib.resources`, so it works installed or in the source tree).
    Raises :class:`ParameterError` for an unknown name, a missing file, malformed YAML,
    duplicate/unknown/missing keys and non-finite or non-numeric values.
    """
    text: str
    if isinstance(path_or_name, Path) or (
            isinstance(path_or_name, str)
            and (path_or_name.endswith(('.yaml', '.yml')) or '/' in path_or_name
                 or '\\' in path_or_name)):
        path = Path(path_or_name)
        default_name = path.stem[len('tyre_'):] if path.stem.startswith('tyre_') else path.stem
        try:
            text = path.read_text(encoding='utf-8')
        except OSError as err:
            raise ParameterError(f'tyre set file {str(path)!r}: {err.strerror or err}') from None
        where = str(path)
    elif isinstance(path_or_name, str):
        default_name = path_or_name
        resource = resources.files('vsc_plant') / 'config' / f'tyre_{path_or_name}.yaml'
        if not resource.is_file():
            raise ParameterError(f'unknown tyre set {path_or_name!r} '
                                 f'(shipped: {", ".join(shipped_tyre_sets()) or "none"})')
        text = resource.read_text(encoding='utf-8')
        where = f'vsc_plant/config/tyre_{path_or_name}.yaml'
    else:
        raise ParameterError(f'tyre set: expected a path or a name, got {path_or_name!r}')
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)   # safe: SafeLoader subclass
    except ParameterError as err:
        raise ParameterError(f'tyre set file {where}: {err}') from None
    except yaml.YAMLError as err:
        raise ParameterError(f'tyre set file {where}: invalid YAML: {err}') from None
    return MF94Coefficients.from_mapping(data, name=default_name)


# --------------------------------------------------------------------------------------------
# The curve
# --------------------------------------------------------------------------------------------

# Load-dependent factors of one channel at one load, PAC94 units:
# (BCD, C, D, E for x >= 0, E for x < 0, Sh, Sv).
_Factors = tuple[float, float, float, float, float, float, float]


def _magic(slip: float, f: _Factors) -> float:
    """The Magic Formula curve, the one place it is written (Pacejka & Bakker 1993; PAC94):
    y = D sin(C atan(B x - E (B x - atan(B x)))) + Sv, x = slip + Sh, B = BCD/(C D).

    E is the one of the side of x (it carries the asymmetry factor 1 -/+ a17, c20, b13) and
    multiplies only B x - atan(B x). At D = 0 (a load where the peak vanishes) y = Sv, instead of
    the 0/0 of B.
    """
    bcd, c, d, e_pos, e_neg, sh, sv = f
    cd = c * d
    if cd == 0.0:
        return sv
    x = slip + sh
    bx = bcd / cd * x
    e = e_pos if x >= 0.0 else e_neg
    return d * _sin(c * _atan(bx - e * (bx - _atan(bx)))) + sv


def _equivalent_slips(kappa: float, alpha: float) -> tuple[float, float, float, float]:
    """Combined slip's equivalent pure slips and direction cosines (see :meth:`Tyre.combined`):
    (kappa_eq, alpha_eq [deg], |sigma_x| / sigma, |sigma_y| / sigma)."""
    q = 1.0 + kappa                   # (1 + kappa) sigma = (kappa, tan alpha)
    if q < 0.0:                       # wheel turning backwards: full sliding
        q = 0.0
    t = _tan(alpha)
    h = _hypot(kappa, t)              # = q sigma
    if h < _SLIP_FLOOR:
        h = _SLIP_FLOOR
    if kappa < 0.0:                   # braking: kappa_eq = -sigma/(1 + sigma)
        kappa_eq = -h / (q + h)
    else:                             # driving: kappa_eq = sigma/(1 - sigma), floored
        den = q - h
        floor = _DRIVE_SIGMA_FLOOR * q
        kappa_eq = h / (den if den > floor else floor)
    alpha_eq_deg = _atan2(h, q) * DEG_PER_RAD   # tan(alpha_eq) = sigma
    if t < 0.0:
        alpha_eq_deg = -alpha_eq_deg
    return kappa_eq, alpha_eq_deg, abs(kappa) / h, abs(t) / h


# --------------------------------------------------------------------------------------------
# The tyre
# --------------------------------------------------------------------------------------------

TYRE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec('cornering_scale', 1.0,
              'scale factor on a3, the cornering stiffness (lambda_Ky)', '',
              lo=0.0, hi=10.0, lo_open=True),
    ParamSpec('mu', 1.0,
              'road friction scale on the peak factors D of Fy, Fx and Mz (1 = the surface the '
              'tyre set was measured on)', '',
              lo=0.0, hi=3.0, lo_open=True),
)
_TYRE_SPEC = {s.name: s for s in TYRE_SPECS}


class Tyre:
    """One Magic Formula '94 tyre with its scaling factors folded in.

    ``Tyre(coefficients, cornering_scale=1.0, mu=1.0)``: see the module docstring for the
    scaling. All methods take the normal load ``fz`` in N (the ``*_at`` functions take
    :meth:`at_load` of it instead); for ``fz <= 0`` (wheel lifted) forces and moments are 0. Slip angles in rad, slip ratios as fractions (kappa = (omega r_e - u)/u).
    NaN inputs propagate to NaN outputs.
    """

    __slots__ = (
        'coefficients', 'cornering_scale', 'mu',
        '_cy', '_ky', '_inv_a4', '_dy2', '_dy1', '_eyp1', '_eyp0', '_eyn1', '_eyn0',
        '_shy1', '_shy0', '_svy1', '_svy0',
        '_cz', '_kz2', '_kz1', '_kz_exp', '_dz2', '_dz1',
        '_ezp2', '_ezp1', '_ezp0', '_ezn2', '_ezn1', '_ezn0', '_shz1', '_shz0', '_svz1', '_svz0',
        '_cx', '_kx2', '_kx1', '_kx_exp', '_dx2', '_dx1',
        '_exp2', '_exp1', '_exp0', '_exn2', '_exn1', '_exn0', '_shx1', '_shx0', '_svx1', '_svx0',
    )

    def __init__(self, coefficients: MF94Coefficients, cornering_scale: float = 1.0,
                 mu: float = 1.0) -> None:
        if not isinstance(coefficients, MF94Coefficients):
            raise ParameterError(f'tyre: expected MF94Coefficients, got '
                                 f'{type(coefficients).__name__}')
        self.coefficients = coefficients
        self.cornering_scale = lam = _TYRE_SPEC['cornering_scale'].check(cornering_scale)
        self.mu = mu = _TYRE_SPEC['mu'].check(mu)
        k = coefficients
        # Fy (gamma = 0). E asymmetry (1 -/+ a17) folded into the two E lines.
        self._cy = k.a0
        self._ky = lam * k.a3
        self._inv_a4 = 1.0 / k.a4
        self._dy2, self._dy1 = mu * k.a1, mu * k.a2
        self._eyp1, self._eyp0 = k.a6 * (1.0 - k.a17), k.a7 * (1.0 - k.a17)
        self._eyn1, self._eyn0 = k.a6 * (1.0 + k.a17), k.a7 * (1.0 + k.a17)
        self._shy1, self._shy0 = k.a8, k.a9
        self._svy1, self._svy0 = mu * k.a11, mu * k.a12
        # Mz (gamma = 0).
        self._cz = k.c0
        self._kz2, self._kz1, self._kz_exp = k.c3, k.c4, -k.c5
        self._dz2, self._dz1 = mu * k.c1, mu * k.c2
        self._ezp2, self._ezp1, self._ezp0 = (c * (1.0 - k.c20) for c in (k.c7, k.c8, k.c9))
        self._ezn2, self._ezn1, self._ezn0 = (c * (1.0 + k.c20) for c in (k.c7, k.c8, k.c9))
        self._shz1, self._shz0 = k.c11, k.c12
        self._svz1, self._svz0 = mu * k.c14, mu * k.c15
        # Fx.
        self._cx = k.b0
        self._kx2, self._kx1, self._kx_exp = k.b3, k.b4, -k.b5
        self._dx2, self._dx1 = mu * k.b1, mu * k.b2
        self._exp2, self._exp1, self._exp0 = (c * (1.0 - k.b13) for c in (k.b6, k.b7, k.b8))
        self._exn2, self._exn1, self._exn0 = (c * (1.0 + k.b13) for c in (k.b6, k.b7, k.b8))
        self._shx1, self._shx0 = k.b9, k.b10
        self._svx1, self._svx0 = mu * k.b11, mu * k.b12
        self._check_signs()

    def __repr__(self) -> str:
        return (f'Tyre({self.coefficients.name!r}, cornering_scale={self.cornering_scale!r}, '
                f'mu={self.mu!r})')

    def _check_signs(self) -> None:
        """Refuse a set not written in this repo's sign convention (checked at 4 kN)."""
        fz = _SIGN_CHECK_LOAD_KN
        name = self.coefficients.name
        for channel, (bcd, _, d, *_), want, coeffs in (
                ('Fy', self._lateral(fz), 1.0, 'lateral.a1..a4'),
                ('Fx', self._longitudinal(fz), 1.0, 'longitudinal.b1..b5'),
                ('Mz', self._aligning(fz), -1.0, 'aligning.c1..c5')):
            if not (bcd * want > 0.0 and d * want > 0.0):
                sense = 'positive' if want > 0 else 'negative (restoring)'
                raise ParameterError(
                    f'tyre set {name!r}: {channel} at {fz:g} kN has BCD = {bcd:.6g} and '
                    f'D = {d:.6g}; both must be {sense} ({coeffs}): the set must be written with '
                    f'Fy > 0 for alpha > 0, Mz restoring and Fx > 0 for kappa > 0 '
                    f'(docs/ARCHITECTURE.md)')

    # -- load-dependent factors: each formula of the README table written once ---------------

    def _lateral(self, fz: float) -> _Factors:
        """Fy factors at fz [kN], gamma = 0 (PAC94, README table row Fy):
        BCD = a3 sin(2 atan(Fz/a4)), C = a0, D = Fz (a1 Fz + a2), E = (a6 Fz + a7)(1 -/+ a17),
        Sh = a8 Fz + a9, Sv = a11 Fz + a12 (scales folded in at construction)."""
        return (self._ky * _sin(2.0 * _atan(fz * self._inv_a4)),
                self._cy,
                fz * (self._dy2 * fz + self._dy1),
                self._eyp1 * fz + self._eyp0,
                self._eyn1 * fz + self._eyn0,
                self._shy1 * fz + self._shy0,
                self._svy1 * fz + self._svy0)

    def _aligning(self, fz: float) -> _Factors:
        """Mz factors at fz [kN], gamma = 0 (PAC94, README table row Mz):
        BCD = (c3 Fz^2 + c4 Fz) exp(-c5 Fz), C = c0, D = c1 Fz^2 + c2 Fz,
        E = (c7 Fz^2 + c8 Fz + c9)(1 -/+ c20), Sh = c11 Fz + c12 (not c11 gamma),
        Sv = c14 Fz + c15."""
        return ((self._kz2 * fz + self._kz1) * fz * _exp(self._kz_exp * fz),
                self._cz,
                (self._dz2 * fz + self._dz1) * fz,
                (self._ezp2 * fz + self._ezp1) * fz + self._ezp0,
                (self._ezn2 * fz + self._ezn1) * fz + self._ezn0,
                self._shz1 * fz + self._shz0,
                self._svz1 * fz + self._svz0)

    def _longitudinal(self, fz: float) -> _Factors:
        """Fx factors at fz [kN] (PAC94, README table row Fx):
        BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz), C = b0, D = b1 Fz^2 + b2 Fz,
        E = (b6 Fz^2 + b7 Fz + b8)(1 -/+ b13), Sh = b9 Fz + b10, Sv = b11 Fz + b12."""
        return ((self._kx2 * fz + self._kx1) * fz * _exp(self._kx_exp * fz),
                self._cx,
                (self._dx2 * fz + self._dx1) * fz,
                (self._exp2 * fz + self._exp1) * fz + self._exp0,
                (self._exn2 * fz + self._exn1) * fz + self._exn0,
                self._shx1 * fz + self._shx0,
                self._svx1 * fz + self._svx0)

    # -- pure slip ------------------------------------------------------------------------------

    def fy0(self, alpha: float, fz: float) -> float:
        """Pure lateral force [N] at slip angle ``alpha`` [rad] and load ``fz`` [N].

        Fy > 0 for alpha > 0 (a leftward force for alpha_kin = delta - (v + x r)/u > 0).
        """
        fz_kn = fz * KN_PER_N
        if fz_kn <= 0.0:
            return 0.0
        return _magic(alpha * DEG_PER_RAD, self._lateral(fz_kn))

    def mz0(self, alpha: float, fz: float) -> float:
        """Pure aligning moment [N m] about the body z axis (up) at ``alpha`` [rad], ``fz`` [N].

        Restoring: for the shipped set Mz < 0 for small alpha > 0 (it turns the wheel back
        towards its direction of travel) and Mz(0) = 0. Beyond about 8 deg (at 4 kN) the fitted
        curve changes sign, as the MF6.2 moment it was fitted to does within the fit's 1.1 N m
        rms over |alpha| <= 15 deg (the pneumatic trail turns negative past the Fy peak); above
        15 deg it is extrapolation (about +35 N m in full sliding at 4 kN).
        """
        fz_kn = fz * KN_PER_N
        if fz_kn <= 0.0:
            return 0.0
        return _magic(alpha * DEG_PER_RAD, self._aligning(fz_kn))

    def fy0_mz0(self, alpha: float, fz: float) -> tuple[float, float]:
        """(:meth:`fy0`, :meth:`mz0`): the pair the tyre interface of the plant asks for (the
        readable one; the plant itself calls :func:`fy0_mz0_at`)."""
        return self.fy0(alpha, fz), self.mz0(alpha, fz)

    def fx0(self, kappa: float, fz: float) -> float:
        """Pure longitudinal force [N] at slip ratio ``kappa`` (fraction, negative braking,
        -1 locked) and load ``fz`` [N]. Fx > 0 for kappa > 0 (traction)."""
        fz_kn = fz * KN_PER_N
        if fz_kn <= 0.0:
            return 0.0
        return _magic(kappa * PERCENT_PER_UNIT, self._longitudinal(fz_kn))

    # -- characteristic values --------------------------------------------------------------------

    def cornering_stiffness(self, fz: float) -> float:
        """dFy/dalpha at x = 0 [N/rad]: BCD [N/deg] * 180/pi (E and Sv do not enter the slope at
        x = 0; with Sh = 0, as in the shipped set, that is alpha = 0). Includes cornering_scale;
        independent of mu."""
        fz_kn = fz * KN_PER_N
        return self._lateral(fz_kn)[0] * DEG_PER_RAD if fz_kn > 0.0 else 0.0

    def aligning_stiffness(self, fz: float) -> float:
        """dMz/dalpha at x = 0 [N m/rad]: BCD of Mz * 180/pi (negative: restoring)."""
        fz_kn = fz * KN_PER_N
        return self._aligning(fz_kn)[0] * DEG_PER_RAD if fz_kn > 0.0 else 0.0

    def slip_stiffness(self, fz: float) -> float:
        """dFx/dkappa at x = 0 [N per unit slip]: BCD [N/%] * 100. Independent of mu."""
        fz_kn = fz * KN_PER_N
        return self._longitudinal(fz_kn)[0] * PERCENT_PER_UNIT if fz_kn > 0.0 else 0.0

    def peak_fy(self, fz: float) -> float:
        """|D| of Fy [N] = mu Fz (a1 Fz + a2): the largest |Fy0| (reached where C atan(.) = pi/2
        if C >= 1; Sv, zero in the shipped set, would add to one side)."""
        fz_kn = fz * KN_PER_N
        return abs(self._lateral(fz_kn)[2]) if fz_kn > 0.0 else 0.0

    def peak_fx(self, fz: float) -> float:
        """|D| of Fx [N] = mu |b1 Fz^2 + b2 Fz| (as peak_fy)."""
        fz_kn = fz * KN_PER_N
        return abs(self._longitudinal(fz_kn)[2]) if fz_kn > 0.0 else 0.0

    # -- paper's linear longitudinal model --------------------------------------------------------

    def linear_fx(self, kappa: float, fz: float, slip_stiffness: float) -> float:
        """Fx = C_sigma kappa [N] (paper eq. 6, C_sigma = ``slip_stiffness`` in N per unit slip),
        saturated at +-peak_fx(fz).

        The saturation goes beyond the paper, whose model is linear: without it a locked wheel
        (kappa = -1) with C_sigma = 81 kN would push back with 81 kN on a 3.8 kN load. Fz <= 0
        gives 0.
        """
        fz_kn = fz * KN_PER_N
        if fz_kn <= 0.0:
            return 0.0
        limit = abs((self._dx2 * fz_kn + self._dx1) * fz_kn)   # |D| of Fx (_longitudinal)
        f = slip_stiffness * kappa
        if f > limit:
            return limit
        if f < -limit:
            return -limit
        return f

    # -- combined slip ----------------------------------------------------------------------------

    def combined(self, kappa: float, alpha: float, fz: float) -> tuple[float, float, float]:
        """(Fx [N], Fy [N], Mz [N m]) under combined slip ``kappa`` (fraction), ``alpha`` [rad].

        Method: the similarity approach with theoretical slip (Pacejka, Tire and Vehicle
        Dynamics, 2nd ed. 2005: theoretical slip of the brush model, ch. 3, used in the
        semi-empirical combined-slip similarity method of ch. 4; reviewed by Sharp & Bettella,
        Vehicle System Dynamics 39(1), 2003). With

            sigma_x = kappa/(1 + kappa),  sigma_y = tan(alpha)/(1 + kappa),
            sigma = hypot(sigma_x, sigma_y),

        each pure-slip curve is evaluated at the pure slip that has the same theoretical slip
        magnitude sigma, and the result is shared out by the direction of the slip vector:

            Fx = (|sigma_x|/sigma) Fx0(kappa_eq),  kappa_eq/(1 + kappa_eq) = sgn(kappa) sigma
            Fy = (|sigma_y|/sigma) Fy0(alpha_eq),  tan(alpha_eq) = sgn(alpha) sigma
            Mz = (|sigma_y|/sigma) Mz0(alpha_eq)   = Mz0(alpha_eq) Fy / Fy0(alpha_eq)

        so kappa_eq = sigma/(1 - sigma) when driving and -sigma/(1 + sigma) when braking.
        Mz is the pure-slip pneumatic trail at the equivalent slip times the combined Fy, a
        simplification: MF-Tyre's extra lever arm s Fx and residual torque are left out.

        Why this method rather than a friction-ellipse reduction: it follows from the brush
        model, keeps each direction's own stiffness at small slip (Fx -> C_kappa sigma_x,
        Fy -> C_alpha sigma_y), and gives the locked wheel its physical limit (force opposite to
        the sliding direction: Fx = cos(alpha) Fx0(-1), Fy = sin(alpha) Fy0(90 deg)). Its known
        weakness, one slip magnitude for two directions, is mild for the shipped set, whose peaks
        lie at similar theoretical slips (about 0.11 to 0.14 longitudinal and 0.16 lateral at
        4 kN). Properties: at kappa = 0 it is fy0, mz0 (to rounding); at alpha = 0 it is fx0; and
        since |Fx0| <= Dx and |Fy0| <= Dy (zero Sv),
        (Fx/Dx)^2 + (Fy/Dy)^2 <= (sigma_x^2 + sigma_y^2)/sigma^2 = 1: the resultant stays inside
        the friction ellipse of the pure-slip peaks.

        Numerics. Everything is multiplied through by q = 1 + kappa, so nothing divides by
        1 + kappa: with h = hypot(kappa, tan(alpha)) = q sigma, the direction cosines are
        |kappa|/h and |tan(alpha)|/h, alpha_eq = sgn(alpha) atan2(h, q) and kappa_eq =
        -h/(q + h) (braking) or h/(q - h) (driving). This is exact for kappa > -1 and takes the
        limit at kappa = -1 (locked wheel, q = 0: alpha_eq = 90 deg, kappa_eq = -1).
        kappa < -1 (wheel turning backwards, e.g. inside an RK stage) is full sliding as when
        locked: q is floored at 0, so the equivalent slips stay at kappa_eq = -1 and
        alpha_eq = 90 deg, while the direction cosines still follow the sliding velocity
        (-kappa u, u tan(alpha)). Guards: h is floored at 1e-12 (zero slip gives 0/0 direction
        cosines; the forces stay linear in the slips below it), and on the driving branch
        1 - sigma at 1e-3
        (sigma -> 1 needs traction with |alpha| > ~45 deg; kappa_eq is capped at ~1000, far into
        saturation). With zero shifts (the shipped set) the forces vanish at zero slip; a set
        with shifts keeps them on the pure-slip axes but gets 0 at kappa = alpha = 0.
        Valid for alpha in (-pi/2, pi/2) and kappa >= -1; finite for every finite input.

        This is the readable reference; the plant calls :func:`combined_at`, the same
        computation with the load's factors precomputed (bit-identical results).
        """
        fz_kn = fz * KN_PER_N
        if fz_kn <= 0.0:
            return (0.0, 0.0, 0.0)
        kappa_eq, alpha_eq_deg, wx, wy = _equivalent_slips(kappa, alpha)
        fx = wx * _magic(kappa_eq * PERCENT_PER_UNIT, self._longitudinal(fz_kn))
        fy = wy * _magic(alpha_eq_deg, self._lateral(fz_kn))
        mz = wy * _magic(alpha_eq_deg, self._aligning(fz_kn))
        return (fx, fy, mz)

    # -- the tyre at one load: the plant's hot path ---------------------------------------------

    def at_load(self, fz: float) -> 'TyreAtLoad | None':
        """The factors of the three curves at load ``fz`` [N], for the ``*_at`` functions;
        None for ``fz <= 0`` (a lifted wheel: every force and moment is then 0).

        A flat tuple of 22 floats: (B, C, D, E for x >= 0, E for x < 0, Sh, Sv) of Fx, then
        of Fy, then of Mz, in PAC94 units, and last |D| of Fx (the limit of
        :meth:`linear_fx`). They are the factors of :meth:`_longitudinal`, :meth:`_lateral`
        and :meth:`_aligning` with B = BCD / (C D) divided out; a channel whose C D is 0 is
        stored with B = D = 0 (its curve is then Sv, as :func:`_magic` gives). The three
        factor functions are written out here, operation for operation
        (``test_tyre_at_a_load_is_the_readable_factors`` holds the two equal, bit for bit).

        Why: the plant holds the normal loads over each RK4 step (:mod:`vsc_plant.model`), so
        the load-dependent factors, a third of the work of a combined-slip call, are computed
        once per wheel and step instead of once per stage and curve.
        """
        f = fz * KN_PER_N
        if f <= 0.0:
            return None
        # Fx: BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz), C = b0, D = b1 Fz^2 + b2 Fz
        cx = self._cx
        dx = (self._dx2 * f + self._dx1) * f
        limit = abs(dx)
        cd = cx * dx
        if cd == 0.0:
            bx = dx = 0.0
        else:
            bx = (self._kx2 * f + self._kx1) * f * _exp(self._kx_exp * f) / cd
        # Fy: BCD = a3 sin(2 atan(Fz/a4)), C = a0, D = Fz (a1 Fz + a2)
        cy = self._cy
        dy = f * (self._dy2 * f + self._dy1)
        cd = cy * dy
        if cd == 0.0:
            by = dy = 0.0
        else:
            by = self._ky * _sin(2.0 * _atan(f * self._inv_a4)) / cd
        # Mz: BCD = (c3 Fz^2 + c4 Fz) exp(-c5 Fz), C = c0, D = c1 Fz^2 + c2 Fz
        cz = self._cz
        dz = (self._dz2 * f + self._dz1) * f
        cd = cz * dz
        if cd == 0.0:
            bz = dz = 0.0
        else:
            bz = (self._kz2 * f + self._kz1) * f * _exp(self._kz_exp * f) / cd
        return (bx, cx, dx,
                (self._exp2 * f + self._exp1) * f + self._exp0,
                (self._exn2 * f + self._exn1) * f + self._exn0,
                self._shx1 * f + self._shx0, self._svx1 * f + self._svx0,
                by, cy, dy, self._eyp1 * f + self._eyp0, self._eyn1 * f + self._eyn0,
                self._shy1 * f + self._shy0, self._svy1 * f + self._svy0,
                bz, cz, dz,
                (self._ezp2 * f + self._ezp1) * f + self._ezp0,
                (self._ezn2 * f + self._ezn1) * f + self._ezn0,
                self._shz1 * f + self._shz0, self._svz1 * f + self._svz0,
                limit)


#: :meth:`Tyre.at_load`: (B, C, D, E+, E-, Sh, Sv) of Fx, Fy and Mz, and |D| of Fx: 22 floats.
TyreAtLoad = tuple[float, ...]


# --------------------------------------------------------------------------------------------
# The curves at one load (HOT PATH): the readable calls with their factors precomputed
# --------------------------------------------------------------------------------------------
#
# Each function is the readable method of the same name without "_at" (Tyre.fy0,
# Tyre.fy0_mz0, Tyre.linear_fx, Tyre.combined), taking Tyre.at_load(fz) instead of fz, with
# _magic written out in its body. Every operation is the readable one, in the same order (B x
# is (BCD / (C D)) x in both), so the results are the same bits:
# test/plant/test_fast_path.py holds them so. Mind that when editing either.

def fy0_at(alpha: float, f: TyreAtLoad | None) -> float:
    """:meth:`Tyre.fy0` at ``f = tyre.at_load(fz)``."""
    if f is None:
        return 0.0
    b, c, d, e_pos, e_neg, sh, sv = f[7:14]
    if d == 0.0:
        return sv
    x = alpha * DEG_PER_RAD + sh
    bx = b * x
    e = e_pos if x >= 0.0 else e_neg
    return d * _sin(c * _atan(bx - e * (bx - _atan(bx)))) + sv


def fy0_mz0_at(alpha: float, f: TyreAtLoad | None) -> tuple[float, float]:
    """:meth:`Tyre.fy0_mz0` at ``f = tyre.at_load(fz)``."""
    if f is None:
        return 0.0, 0.0
    _, _, _, _, _, _, _, by, cy, dy, eyp, eyn, shy, svy, bz, cz, dz, ezp, ezn, shz, svz, _ = f
    a = alpha * DEG_PER_RAD
    if dy == 0.0:
        fy = svy
    else:
        x = a + shy
        bx = by * x
        e = eyp if x >= 0.0 else eyn
        fy = dy * _sin(cy * _atan(bx - e * (bx - _atan(bx)))) + svy
    if dz == 0.0:
        return fy, svz
    x = a + shz
    bx = bz * x
    e = ezp if x >= 0.0 else ezn
    return fy, dz * _sin(cz * _atan(bx - e * (bx - _atan(bx)))) + svz


def linear_fx_at(kappa: float, f: TyreAtLoad | None, slip_stiffness: float) -> float:
    """:meth:`Tyre.linear_fx` at ``f = tyre.at_load(fz)``: C_sigma kappa within +-|D| of Fx."""
    if f is None:
        return 0.0
    limit = f[21]
    force = slip_stiffness * kappa
    if force > limit:
        return limit
    if force < -limit:
        return -limit
    return force


def combined_at(kappa: float, alpha: float, f: TyreAtLoad | None) -> tuple[float, float, float]:
    """:meth:`Tyre.combined` at ``f = tyre.at_load(fz)``: (Fx [N], Fy [N], Mz [N m])."""
    if f is None:
        return (0.0, 0.0, 0.0)
    bx_, cx, dx, exp_, exn, shx, svx, by, cy, dy, eyp, eyn, shy, svy, bz, cz, dz, ezp, ezn, \
        shz, svz, _ = f
    kappa_eq, a, wx, wy = _equivalent_slips(kappa, alpha)
    # Fx = (|sigma_x|/sigma) Fx0(kappa_eq [%])
    if dx == 0.0:
        fx0 = svx
    else:
        x = kappa_eq * PERCENT_PER_UNIT + shx
        bx = bx_ * x
        e = exp_ if x >= 0.0 else exn
        fx0 = dx * _sin(cx * _atan(bx - e * (bx - _atan(bx)))) + svx
    fx = wx * fx0
    # Fy = (|sigma_y|/sigma) Fy0(alpha_eq [deg])
    if dy == 0.0:
        fy = wy * svy
    else:
        x = a + shy
        bx = by * x
        e = eyp if x >= 0.0 else eyn
        fy = wy * (dy * _sin(cy * _atan(bx - e * (bx - _atan(bx)))) + svy)
    # Mz = (|sigma_y|/sigma) Mz0(alpha_eq [deg])
    if dz == 0.0:
        return (fx, fy, wy * svz)
    x = a + shz
    bx = bz * x
    e = ezp if x >= 0.0 else ezn
    return (fx, fy, wy * (dz * _sin(cz * _atan(bx - e * (bx - _atan(bx)))) + svz))


# The at-load functions as methods too, so that the plant finds them on the tyre object (a
# tyre of another kind, such as vsc_plant.model.LinearTyre, brings its own).
Tyre.fy0_at = staticmethod(fy0_at)
Tyre.fy0_mz0_at = staticmethod(fy0_mz0_at)
Tyre.linear_fx_at = staticmethod(linear_fx_at)
Tyre.combined_at = staticmethod(combined_at)


def tyre_from_set(path_or_name: Union[str, Path] = DEFAULT_TYRE_SET, cornering_scale: float = 1.0,
                  mu: float = 1.0) -> Tyre:
    """Convenience: ``Tyre(load_tyre_set(path_or_name), cornering_scale, mu)``."""
    return Tyre(load_tyre_set(path_or_name), cornering_scale=cornering_scale, mu=mu)
