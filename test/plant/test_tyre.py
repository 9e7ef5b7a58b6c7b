"""Tests of vsc_plant.tyre (Magic Formula '94) against closed-form values.

Expected values come from the coefficients through the formulas of the reference table
(shared/reference/README.md), transcribed independently below (``_ref_*``), or from properties
the maths guarantees (odd symmetry, the peak |D| where C atan(.) = pi/2, the friction ellipse of
the similarity method); none is copied from the implementation's output.
"""
from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from vsc_plant.paramspec import ParameterError
from vsc_plant.tyre import (MF94Coefficients, Tyre, load_tyre_set, shipped_tyre_sets,
                            tyre_from_set)

SHIPPED = Path(str(resources.files('vsc_plant') / 'config' / 'tyre_tno_205_60R15.yaml'))
REFERENCE = Path('/work/shared/reference/mf94-car-tyre.yaml')
LOADS = (1500.0, 2220.0, 3791.6, 6000.0)   # N: light, static rear, static front, heavy
D2R = math.pi / 180.0


@pytest.fixture(scope='module')
def k() -> MF94Coefficients:
    return load_tyre_set('tno_205_60R15')


@pytest.fixture(scope='module')
def tyre(k) -> Tyre:
    return Tyre(k)


# -- an independent transcription of the README table (gamma = 0; Fz kN, deg, %) ----------------

def _sgn(x: float) -> float:
    return (x > 0) - (x < 0)


def _mf(B, C, D, E, x, Sv):
    return D * math.sin(C * math.atan(B * x - E * (B * x - math.atan(B * x)))) + Sv


def _ref_fy_parts(k, fz, lam=1.0, mu=1.0):
    """(B, C, D, E(x), Sh, Sv) of Fy at fz [kN]."""
    C = k.a0
    D = mu * fz * (k.a1 * fz + k.a2)
    BCD = lam * k.a3 * math.sin(2 * math.atan(fz / k.a4))
    Sh = k.a8 * fz + k.a9
    Sv = mu * (k.a11 * fz + k.a12)
    return BCD / (C * D), C, D, (lambda x: (k.a6 * fz + k.a7) * (1 - k.a17 * _sgn(x))), Sh, Sv


def _ref_fy(k, alpha_deg, fz, lam=1.0, mu=1.0):
    B, C, D, E, Sh, Sv = _ref_fy_parts(k, fz, lam, mu)
    x = alpha_deg + Sh
    return _mf(B, C, D, E(x), x, Sv)


def _ref_mz(k, alpha_deg, fz, mu=1.0):
    C = k.c0
    D = mu * (k.c1 * fz ** 2 + k.c2 * fz)
    BCD = (k.c3 * fz ** 2 + k.c4 * fz) * math.exp(-k.c5 * fz)
    Sh = k.c11 * fz + k.c12
    Sv = mu * (k.c14 * fz + k.c15)
    x = alpha_deg + Sh
    E = (k.c7 * fz ** 2 + k.c8 * fz + k.c9) * (1 - k.c20 * _sgn(x))
    return _mf(BCD / (C * D), C, D, E, x, Sv)


def _ref_fx(k, kappa_pct, fz, mu=1.0):
    C = k.b0
    D = mu * (k.b1 * fz ** 2 + k.b2 * fz)
    BCD = (k.b3 * fz ** 2 + k.b4 * fz) * math.exp(-k.b5 * fz)
    Sh = k.b9 * fz + k.b10
    Sv = mu * (k.b11 * fz + k.b12)
    x = kappa_pct + Sh
    E = (k.b6 * fz ** 2 + k.b7 * fz + k.b8) * (1 - k.b13 * _sgn(x))
    return _mf(BCD / (C * D), C, D, E, x, Sv)


def _argmax(f, lo, hi, n=400):
    """Maximiser of f on [lo, hi]: grid, then golden section around the best grid point."""
    xs = [lo + (hi - lo) * i / n for i in range(n + 1)]
    i = max(range(len(xs)), key=lambda j: f(xs[j]))
    a, b = xs[max(i - 1, 0)], xs[min(i + 1, n)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(100):
        c, d = b - g * (b - a), a + g * (b - a)
        if f(c) > f(d):
            b = d
        else:
            a = c
    return (a + b) / 2


def _with(k, **changes) -> MF94Coefficients:
    return dataclasses.replace(k, **changes)


# -- the shipped set ----------------------------------------------------------------------------

def test_shipped_set_by_name_and_path(k):
    assert 'tno_205_60R15' in shipped_tyre_sets()
    assert load_tyre_set(SHIPPED) == k
    assert load_tyre_set(str(SHIPPED)) == k
    assert k.name == 'tno_205_60R15'


def test_shipped_set_matches_reference_file(k):
    if not REFERENCE.is_file():
        pytest.skip('shared reference data not present')
    ref = yaml.safe_load(REFERENCE.read_text())['tno_205_60R15_pac94']
    for section in ('lateral', 'aligning', 'longitudinal'):
        for name, value in ref[section].items():
            assert getattr(k, name) == float(value), f'{section}.{name}'


def test_published_cornering_stiffness(tyre):
    # shared/reference/README.md: 52,039 N/rad per tyre at the Escort's static front load.
    assert tyre.cornering_stiffness(3791.6) == pytest.approx(52039.0, rel=2e-5)
    # Paper: 120,000 N/rad per front axle; a3 scaled by 1.153 gives 60,000 per tyre.
    front = Tyre(tyre.coefficients, cornering_scale=1.153)
    assert front.cornering_stiffness(3791.6) == pytest.approx(60000.0, rel=1e-3)
    assert 2 * front.cornering_stiffness(3791.6) == pytest.approx(120000.0, rel=1e-3)


# -- pure lateral force -------------------------------------------------------------------------

@pytest.mark.parametrize('fz', LOADS)
@pytest.mark.parametrize('lam', (1.0, 1.153))
def test_cornering_stiffness_is_bcd(k, fz, lam):
    t = Tyre(k, cornering_scale=lam)
    fz_kn = fz / 1000
    expected = lam * k.a3 * math.sin(2 * math.atan(fz_kn / k.a4)) * 180 / math.pi
    assert t.cornering_stiffness(fz) == pytest.approx(expected, rel=1e-12)
    h = 1e-6
    slope = (t.fy0(h, fz) - t.fy0(-h, fz)) / (2 * h)
    assert slope == pytest.approx(expected, rel=1e-7)


@pytest.mark.parametrize('fz', LOADS)
def test_fy0_matches_reference_formula(k, tyre, fz):
    for deg in (-60, -12, -3, -0.5, 0.0, 0.5, 3, 9, 12, 25, 60, 89.9):
        assert tyre.fy0(deg * D2R, fz) == pytest.approx(_ref_fy(k, deg, fz / 1000), rel=1e-12,
                                                       abs=1e-9)


@pytest.mark.parametrize('fz', LOADS)
def test_fy_peak_is_d_where_derivative_vanishes(k, tyre, fz):
    fz_kn = fz / 1000
    d = fz_kn * (k.a1 * fz_kn + k.a2)
    a_star = _argmax(lambda a: tyre.fy0(a, fz), 0.0, 30 * D2R)
    assert tyre.fy0(a_star, fz) == pytest.approx(d, rel=5e-3)
    assert tyre.fy0(a_star, fz) <= d * (1 + 1e-12)
    assert tyre.peak_fy(fz) == pytest.approx(d, rel=1e-12)
    # Stationary point of D sin(C atan(phi)): C atan(phi(x*)) = pi/2.
    B, C, _, E, Sh, _ = _ref_fy_parts(k, fz_kn)
    x = a_star / D2R + Sh
    phi = B * x - E(x) * (B * x - math.atan(B * x))
    assert C * math.atan(phi) == pytest.approx(math.pi / 2, abs=1e-4)
    # ... and the negative side mirrors it.
    assert min(tyre.fy0(-a, fz) for a in (a_star * 0.9, a_star, a_star * 1.1)) == \
        pytest.approx(-d, rel=5e-3)


@pytest.mark.parametrize('fz', LOADS)
def test_odd_symmetry(tyre, fz):
    for deg in (0.1, 1, 4, 9, 20, 45, 80):
        a = deg * D2R
        assert tyre.fy0(-a, fz) == -tyre.fy0(a, fz)
        assert tyre.mz0(-a, fz) == -tyre.mz0(a, fz)
    for kappa in (0.001, 0.05, 0.12, 0.5, 1.0):
        assert tyre.fx0(-kappa, fz) == -tyre.fx0(kappa, fz)
    assert tyre.fy0(0.0, fz) == 0.0 and tyre.fx0(0.0, fz) == 0.0


def test_curvature_asymmetry_uses_sgn_inside_e(k):
    """a17 != 0: E = (a6 Fz + a7)(1 - a17 sgn x) on each side (the reference's pitfall: not
    E sgn(x)). Checked against the transcription on both sides, where the two differ."""
    ka = _with(k, a17=0.3, c20=0.2, b13=0.1)
    t = Tyre(ka)
    for deg in (-15, -6, 6, 15):
        assert t.fy0(deg * D2R, 4000) == pytest.approx(_ref_fy(ka, deg, 4.0), rel=1e-12)
        assert t.mz0(deg * D2R, 4000) == pytest.approx(_ref_mz(ka, deg, 4.0), rel=1e-12)
    for pct in (-30, -10, 10, 30):
        assert t.fx0(pct / 100, 4000) == pytest.approx(_ref_fx(ka, pct, 4.0), rel=1e-12)
    assert t.fy0(15 * D2R, 4000) != -t.fy0(-15 * D2R, 4000)


def test_shifts_follow_reference_formulas(k):
    """Non-zero shifts (none in the shipped set): Sh, Sv of all three channels, Mz's Sh =
    c11 Fz + c12 (not c11 gamma)."""
    ks = _with(k, a8=0.05, a9=-0.3, a11=5.0, a12=-20.0, c11=0.2, c12=0.1, c14=0.3, c15=-0.5,
               b9=0.03, b10=-0.1, b11=2.0, b12=-10.0)
    t = Tyre(ks, cornering_scale=1.2)
    for fz in (2000.0, 5000.0):
        for deg in (-10, -1, 0, 1, 10):
            assert t.fy0(deg * D2R, fz) == pytest.approx(_ref_fy(ks, deg, fz / 1000, lam=1.2),
                                                         rel=1e-12)
            assert t.mz0(deg * D2R, fz) == pytest.approx(_ref_mz(ks, deg, fz / 1000), rel=1e-12)
        for pct in (-20, -1, 0, 1, 20):
            assert t.fx0(pct / 100, fz) == pytest.approx(_ref_fx(ks, pct, fz / 1000), rel=1e-12)


# -- aligning moment ----------------------------------------------------------------------------

@pytest.mark.parametrize('fz', LOADS)
def test_mz_restoring_and_zero_at_zero_slip(k, tyre, fz):
    assert tyre.mz0(0.0, fz) == 0.0
    for deg in (0.2, 1, 2, 4):
        a = deg * D2R
        assert tyre.fy0(a, fz) > 0 and tyre.mz0(a, fz) < 0
        assert tyre.fy0(-a, fz) < 0 and tyre.mz0(-a, fz) > 0
    fz_kn = fz / 1000
    expected = (k.c3 * fz_kn ** 2 + k.c4 * fz_kn) * math.exp(-k.c5 * fz_kn) * 180 / math.pi
    assert expected < 0
    assert tyre.aligning_stiffness(fz) == pytest.approx(expected, rel=1e-12)
    h = 1e-6
    assert (tyre.mz0(h, fz) - tyre.mz0(-h, fz)) / (2 * h) == pytest.approx(expected, rel=1e-6)
    for deg in (-20, -5, 3, 12):
        assert tyre.mz0(deg * D2R, fz) == pytest.approx(_ref_mz(k, deg, fz_kn), rel=1e-12)


# -- longitudinal force -------------------------------------------------------------------------

@pytest.mark.parametrize('fz', LOADS)
def test_fx_slip_stiffness_and_peak(k, tyre, fz):
    fz_kn = fz / 1000
    bcd = (k.b3 * fz_kn ** 2 + k.b4 * fz_kn) * math.exp(-k.b5 * fz_kn)   # N per %
    assert tyre.slip_stiffness(fz) == pytest.approx(bcd * 100, rel=1e-12)
    h = 1e-7
    assert (tyre.fx0(h, fz) - tyre.fx0(-h, fz)) / (2 * h) == pytest.approx(bcd * 100, rel=1e-7)
    d = k.b1 * fz_kn ** 2 + k.b2 * fz_kn
    assert tyre.peak_fx(fz) == pytest.approx(d, rel=1e-12)
    assert tyre.fx0(_argmax(lambda s: tyre.fx0(s, fz), 0.0, 0.6), fz) == pytest.approx(d, rel=5e-3)
    assert tyre.fx0(-_argmax(lambda s: -tyre.fx0(-s, fz), 0.0, 0.6), fz) == \
        pytest.approx(-d, rel=5e-3)
    for pct in (-100, -15, -2, 3, 40, 1000):
        assert tyre.fx0(pct / 100, fz) == pytest.approx(_ref_fx(k, pct, fz_kn), rel=1e-12)


def test_vehicle_preset_slip_stiffness(tyre):
    # vehicle_sedan.yaml quotes Kxk = 81,244 N per unit slip at 3.79 kN from the MF6.2 file.
    assert tyre.slip_stiffness(3791.6) == pytest.approx(81244.0, rel=1e-4)


# -- friction scaling ---------------------------------------------------------------------------

@pytest.mark.parametrize('fz', (2220.0, 3791.6))
def test_mu_halves_peaks_and_keeps_stiffness(k, tyre, fz):
    half = Tyre(k, mu=0.5)
    fz_kn = fz / 1000
    dy = fz_kn * (k.a1 * fz_kn + k.a2)
    dx = k.b1 * fz_kn ** 2 + k.b2 * fz_kn
    assert half.fy0(_argmax(lambda a: half.fy0(a, fz), 0.0, 30 * D2R), fz) == \
        pytest.approx(0.5 * dy, rel=5e-3)
    assert half.fx0(_argmax(lambda s: half.fx0(s, fz), 0.0, 0.6), fz) == \
        pytest.approx(0.5 * dx, rel=5e-3)
    assert half.peak_fy(fz) == pytest.approx(0.5 * tyre.peak_fy(fz), rel=1e-12)
    assert half.peak_fx(fz) == pytest.approx(0.5 * tyre.peak_fx(fz), rel=1e-12)
    h = 1e-6
    for t in (tyre, half):
        assert (t.fy0(h, fz) - t.fy0(-h, fz)) / (2 * h) == \
            pytest.approx(tyre.cornering_stiffness(fz), rel=1e-6)
        assert (t.fx0(h, fz) - t.fx0(-h, fz)) / (2 * h) == \
            pytest.approx(tyre.slip_stiffness(fz), rel=1e-6)
    assert half.cornering_stiffness(fz) == tyre.cornering_stiffness(fz)
    assert half.slip_stiffness(fz) == tyre.slip_stiffness(fz)
    # Zero shifts: the similarity rule F(s; mu) = mu F(s/mu; 1), for all three channels.
    for deg in (1, 4, 10, 30):
        a = deg * D2R
        assert half.fy0(a, fz) == pytest.approx(0.5 * tyre.fy0(2 * a, fz), rel=1e-12)
        assert half.mz0(a, fz) == pytest.approx(0.5 * tyre.mz0(2 * a, fz), rel=1e-12)
    for kappa in (0.02, 0.1, 0.4):
        assert half.fx0(kappa, fz) == pytest.approx(0.5 * tyre.fx0(2 * kappa, fz), rel=1e-12)


# -- lifted wheel and finiteness ----------------------------------------------------------------

@pytest.mark.parametrize('fz', (0.0, -0.0, -1.0, -5000.0, 1e-324))
def test_zero_or_negative_load_gives_zero(tyre, fz):
    for a in (-1.0, 0.0, 0.1, 1.5):
        assert tyre.fy0(a, fz) == 0.0 and tyre.mz0(a, fz) == 0.0
    for kappa in (-1.0, 0.0, 0.1, 10.0):
        assert tyre.fx0(kappa, fz) == 0.0
        assert tyre.linear_fx(kappa, fz, 81244.0) == 0.0
        assert tyre.combined(kappa, 0.1, fz) == (0.0, 0.0, 0.0)
    assert tyre.cornering_stiffness(fz) == 0.0 and tyre.slip_stiffness(fz) == 0.0
    assert tyre.peak_fy(fz) == 0.0 and tyre.peak_fx(fz) == 0.0


def test_force_vanishes_continuously_as_load_goes_to_zero(k, tyre):
    # Bounds from the friction coefficients at Fz -> 0: mu_y = a2/1000, mu_x = b2/1000.
    mu_y, mu_x = k.a2 / 1000, k.b2 / 1000
    for fz in (1e-3, 1e-9, 1e-300, 1e-320):
        assert 0.0 <= tyre.fy0(0.1, fz) <= mu_y * fz
        assert 0.0 <= tyre.fx0(0.1, fz) <= mu_x * fz
        fx, fy, _ = tyre.combined(-0.1, 0.1, fz)
        assert abs(fx) <= mu_x * fz and abs(fy) <= mu_y * fz
    assert tyre.fy0(0.1, 1e-3) > 0.0 and tyre.fx0(0.1, 1e-3) > 0.0


_ALPHAS = [s * a for s in (-1, 1) for a in (0.0, 1e-9, 0.01, 0.1, 0.5, 1.0, 1.5,
                                            math.pi / 2 - 1e-6, math.pi / 2 - 1e-12)]
_KAPPAS = [-1.0, -1 + 1e-12, -0.999, -0.5, -0.12, -1e-9, 0.0, 1e-9, 0.12, 1.0, 3.0, 10.0]
_FZS = [-1000.0, 0.0, 1e-6, 500.0, 3791.6, 8000.0, 20000.0]


def test_everything_finite_on_the_domain(tyre):
    for fz in _FZS:
        for a in _ALPHAS:
            assert math.isfinite(tyre.fy0(a, fz)) and math.isfinite(tyre.mz0(a, fz))
        for kappa in _KAPPAS:
            assert math.isfinite(tyre.fx0(kappa, fz))
            assert math.isfinite(tyre.linear_fx(kappa, fz, 81244.0))
            for a in _ALPHAS:
                assert all(math.isfinite(v) for v in tyre.combined(kappa, a, fz)), (kappa, a, fz)


# -- combined slip ------------------------------------------------------------------------------

@pytest.mark.parametrize('fz', LOADS)
def test_combined_reduces_to_pure_lateral_at_zero_kappa(tyre, fz):
    for a in _ALPHAS:
        fx, fy, mz = tyre.combined(0.0, a, fz)
        assert fx == 0.0
        assert fy == pytest.approx(tyre.fy0(a, fz), rel=1e-12, abs=1e-9)
        assert mz == pytest.approx(tyre.mz0(a, fz), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize('fz', LOADS)
def test_combined_reduces_to_pure_longitudinal_at_zero_alpha(tyre, fz):
    for kappa in _KAPPAS:
        fx, fy, mz = tyre.combined(kappa, 0.0, fz)
        assert fx == pytest.approx(tyre.fx0(kappa, fz), rel=1e-12, abs=1e-9), kappa
        assert fy == 0.0 and mz == 0.0


def test_combined_reductions_with_shifts(k):
    ks = _with(k, a8=0.05, a9=-0.3, a11=5.0, a12=-20.0, c11=0.2, c12=0.1, c14=0.3, c15=-0.5,
               b9=0.03, b10=-0.1, b11=2.0, b12=-10.0, a17=0.1, b13=0.05)
    t = Tyre(ks)
    for a in (-0.3, -0.02, 0.02, 0.3):
        _, fy, mz = t.combined(0.0, a, 4000)
        assert fy == pytest.approx(t.fy0(a, 4000), rel=1e-12)
        assert mz == pytest.approx(t.mz0(a, 4000), rel=1e-12)
    for kappa in (-1.0, -0.2, -0.01, 0.01, 0.2, 5.0):
        assert t.combined(kappa, 0.0, 4000)[0] == pytest.approx(t.fx0(kappa, 4000), rel=1e-12)


@pytest.mark.parametrize('scales', ((1.0, 1.0), (1.153, 1.0), (1.0, 0.4), (0.8, 1.3)))
def test_combined_stays_inside_the_friction_ellipse(k, scales):
    t = Tyre(k, cornering_scale=scales[0], mu=scales[1])
    for fz in LOADS:
        px, py = t.peak_fx(fz), t.peak_fy(fz)
        for kappa in _KAPPAS + [-0.05, -0.2, 0.05, 0.3]:
            for a in _ALPHAS + [0.05, -0.15, 0.25]:
                fx, fy, _ = t.combined(kappa, a, fz)
                assert (fx / px) ** 2 + (fy / py) ** 2 <= 1 + 1e-12, (kappa, a, fz)
                assert math.hypot(fx, fy) <= max(px, py) * (1 + 1e-12)


@settings(max_examples=400, derandomize=True, deadline=None)
@given(kappa=st.floats(-1.0, 10.0), alpha=st.floats(-math.pi / 2, math.pi / 2,
                                                    exclude_min=True, exclude_max=True),
       fz=st.floats(-2000.0, 12000.0))
def test_combined_finite_and_bounded_property(kappa, alpha, fz):
    t = _SHIPPED_TYRE
    fx, fy, mz = t.combined(kappa, alpha, fz)
    assert math.isfinite(fx) and math.isfinite(fy) and math.isfinite(mz)
    if t.peak_fx(fz) > 0.0:   # 0 for fz <= 0, and where fz [kN] underflows
        assert (fx / t.peak_fx(fz)) ** 2 + (fy / t.peak_fy(fz)) ** 2 <= 1 + 1e-12
    # Force directions follow the slips: Fx with kappa, Fy with alpha (Mz restoring sign is
    # only guaranteed at small slip, so it is not asserted here).
    assert fx * kappa >= 0 and fy * alpha >= 0


_SHIPPED_TYRE = tyre_from_set()


def test_combined_small_slip_is_linear_in_theoretical_slip(tyre):
    fz = 3791.6
    for kappa, a in ((1e-5, 1e-5), (-2e-5, 1e-5), (3e-6, -2e-5)):
        fx, fy, _ = tyre.combined(kappa, a, fz)
        q = 1 + kappa
        assert fx == pytest.approx(tyre.slip_stiffness(fz) * kappa / q, rel=1e-4)
        assert fy == pytest.approx(tyre.cornering_stiffness(fz) * math.tan(a) / q, rel=1e-4)


def test_combined_mirror_symmetry(tyre):
    for kappa in (-1.0, -0.3, 0.0, 0.2):
        for a in (0.02, 0.2, 1.0):
            fx, fy, mz = tyre.combined(kappa, a, 3000)
            assert tyre.combined(kappa, -a, 3000) == (fx, -fy, -mz)


def test_braking_reduces_side_force(tyre):
    fz, a = 3791.6, 4 * D2R
    fys = [tyre.combined(kappa, a, fz)[1] for kappa in (0.0, -0.02, -0.05, -0.1, -0.3, -1.0)]
    assert all(f1 > f2 > 0 for f1, f2 in zip(fys, fys[1:]))


def test_locked_wheel_limit(tyre):
    """kappa = -1: sigma -> infinity, the tyre slides. The method's limit: Fx = cos(alpha)
    Fx0(-1), Fy = sin(alpha) Fy0(90 deg), Mz = sin(alpha) Mz0(90 deg), all finite."""
    fz = 3791.6
    for a in (0.0, 0.05, 0.3, -0.3, 1.2):
        fx, fy, mz = tyre.combined(-1.0, a, fz)
        assert fx == pytest.approx(math.cos(a) * tyre.fx0(-1.0, fz), rel=1e-12)
        assert fy == pytest.approx(math.sin(a) * tyre.fy0(math.pi / 2, fz), rel=1e-12, abs=1e-9)
        assert mz == pytest.approx(math.sin(a) * tyre.mz0(math.pi / 2, fz), rel=1e-12, abs=1e-9)
        # Backwards rotation (kappa < -1, e.g. inside an integrator stage): full sliding as when
        # locked, the force along the sliding velocity (-kappa u, u tan(alpha)).
        fx, fy, mz = tyre.combined(-1.5, a, fz)
        c, s = 1.5 / math.hypot(1.5, math.tan(a)), math.tan(a) / math.hypot(1.5, math.tan(a))
        assert fx == pytest.approx(c * tyre.fx0(-1.0, fz), rel=1e-12)
        assert fy == pytest.approx(s * tyre.fy0(math.pi / 2, fz), rel=1e-12, abs=1e-9)
        assert mz == pytest.approx(s * tyre.mz0(math.pi / 2, fz), rel=1e-12, abs=1e-9)
    # Approaching lock is continuous.
    near = tyre.combined(-1 + 1e-9, 0.3, fz)
    at = tyre.combined(-1.0, 0.3, fz)
    assert near == pytest.approx(at, rel=1e-6)


# -- the paper's linear longitudinal model ------------------------------------------------------

def test_linear_fx_slope_and_saturation(tyre):
    fz, c = 3791.6, 81244.0
    assert tyre.linear_fx(0.01, fz, c) == pytest.approx(c * 0.01, rel=1e-12)
    assert tyre.linear_fx(-0.02, fz, c) == pytest.approx(-c * 0.02, rel=1e-12)
    fz_kn = fz / 1000
    k = tyre.coefficients
    d = k.b1 * fz_kn ** 2 + k.b2 * fz_kn
    assert tyre.linear_fx(-1.0, fz, c) == pytest.approx(-d, rel=1e-12)   # not -81 kN
    assert tyre.linear_fx(10.0, fz, c) == pytest.approx(d, rel=1e-12)
    half = Tyre(k, mu=0.5)
    assert half.linear_fx(-1.0, fz, c) == pytest.approx(-0.5 * d, rel=1e-12)


# -- parameter refusals -------------------------------------------------------------------------

def _shipped_data() -> dict:
    return yaml.safe_load(SHIPPED.read_text())


def _write(tmp_path: Path, data) -> Path:
    p = tmp_path / 'tyre_test.yaml'
    p.write_text(yaml.safe_dump(data))
    return p


def test_loader_roundtrip_through_tmp_file(tmp_path, k):
    assert load_tyre_set(_write(tmp_path, _shipped_data())) == k


@pytest.mark.parametrize('section, key, value, words', [
    ('lateral', 'a3', float('nan'), ('lateral.a3', 'not finite')),
    ('aligning', 'c4', float('inf'), ('aligning.c4', 'not finite')),
    ('longitudinal', 'b2', float('-inf'), ('longitudinal.b2', 'not finite')),
    ('lateral', 'a7', 'fast', ('lateral.a7', 'expected a number')),
    ('lateral', 'a7', '1e-3', ('lateral.a7', 'expected a number')),
    ('aligning', 'c9', True, ('aligning.c9', 'expected a number')),
    ('lateral', 'a0', 0.0, ('lateral.a0',)),
    ('longitudinal', 'b0', -1.5, ('longitudinal.b0',)),
    ('aligning', 'c0', 0.0, ('aligning.c0',)),
    ('lateral', 'a4', 0.0, ('lateral.a4',)),
])
def test_loader_refuses_bad_values(tmp_path, section, key, value, words):
    data = _shipped_data()
    data[section][key] = value
    with pytest.raises(ParameterError) as err:
        load_tyre_set(_write(tmp_path, data))
    for w in words:
        assert w in str(err.value)


def test_loader_refuses_missing_and_unknown_keys(tmp_path):
    data = _shipped_data()
    del data['lateral']['a17']
    with pytest.raises(ParameterError, match=r'missing coefficient.*lateral\.a17'):
        load_tyre_set(_write(tmp_path, data))
    data = _shipped_data()
    data['aligning']['c21'] = 0.0
    with pytest.raises(ParameterError, match=r'unknown coefficient.*aligning\.c21'):
        load_tyre_set(_write(tmp_path, data))
    data = _shipped_data()
    data['lateral']['b3'] = data['longitudinal'].pop('b3')
    with pytest.raises(ParameterError, match=r'lateral\.b3.*b3 belongs in longitudinal'):
        load_tyre_set(_write(tmp_path, data))
    data = _shipped_data()
    data['camber'] = {'a5': 0.0}
    with pytest.raises(ParameterError, match=r'unknown section.*camber'):
        load_tyre_set(_write(tmp_path, data))
    data = _shipped_data()
    del data['longitudinal']
    with pytest.raises(ParameterError, match=r"missing section 'longitudinal'"):
        load_tyre_set(_write(tmp_path, data))
    data = _shipped_data()
    data['aligning'] = [1.0, 2.0]
    with pytest.raises(ParameterError, match=r"section 'aligning' must be a mapping"):
        load_tyre_set(_write(tmp_path, data))
    with pytest.raises(ParameterError, match='expected a mapping'):
        load_tyre_set(_write(tmp_path, [1, 2, 3]))


def test_loader_refuses_duplicate_keys_bad_yaml_and_unknown_names(tmp_path):
    text = SHIPPED.read_text().replace('  a4: 6.8176', '  a4: 6.8176\n  a3: 1.0', 1)
    p = tmp_path / 'dup.yaml'
    p.write_text(text)
    with pytest.raises(ParameterError, match=r"duplicate key 'a3'"):
        load_tyre_set(p)
    p.write_text('lateral: [unclosed')
    with pytest.raises(ParameterError, match='invalid YAML'):
        load_tyre_set(p)
    with pytest.raises(ParameterError, match=r"unknown tyre set 'no_such_tyre'.*tno_205_60R15"):
        load_tyre_set('no_such_tyre')
    with pytest.raises(ParameterError, match='tyre set file'):
        load_tyre_set(tmp_path / 'absent.yaml')
    with pytest.raises(ParameterError):
        load_tyre_set(42)   # type: ignore[arg-type]


def test_coefficients_are_frozen_and_validated_on_construction(k):
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.a3 = 1.0   # type: ignore[misc]
    with pytest.raises(ParameterError, match=r'lateral\.a2.*not finite'):
        _with(k, a2=float('nan'))


@pytest.mark.parametrize('kwargs, word', [
    ({'mu': 0.0}, 'mu'), ({'mu': -0.5}, 'mu'), ({'mu': float('nan')}, 'mu'),
    ({'cornering_scale': 0.0}, 'cornering_scale'),
    ({'cornering_scale': float('inf')}, 'cornering_scale'),
    ({'cornering_scale': '1.1'}, 'cornering_scale'),
])
def test_tyre_refuses_bad_scales(k, kwargs, word):
    with pytest.raises(ParameterError, match=word):
        Tyre(k, **kwargs)


@pytest.mark.parametrize('changes, channel', [
    ({'a2': -942.85, 'a1': 16.1125}, 'Fy'),          # Fy < 0 for alpha > 0 (SAE-like)
    ({'a3': -1069.12}, 'Fy'),
    ({'c1': 1.67629, 'c2': 4.56912, 'c3': -4.9032e-05, 'c4': 5.44218}, 'Mz'),   # not restoring
    ({'b2': -1124.9, 'b1': 20.675}, 'Fx'),
])
def test_tyre_refuses_sets_in_another_sign_convention(k, changes, channel):
    with pytest.raises(ParameterError, match=channel):
        Tyre(_with(k, **changes))


def _readable_at_load(tyre, fz):
    """Tyre.at_load from the readable factor functions: B = BCD / (C D), or B = D = 0."""
    fz_kn = fz * 1e-3
    if fz_kn <= 0.0:
        return None
    out = ()
    for bcd, c, d, e_pos, e_neg, sh, sv in (tyre._longitudinal(fz_kn), tyre._lateral(fz_kn),
                                           tyre._aligning(fz_kn)):
        out += (0.0, c, 0.0) if c * d == 0.0 else (bcd / (c * d), c, d)
        out += (e_pos, e_neg, sh, sv)
    return out + (abs(tyre._longitudinal(fz_kn)[2]),)


@pytest.mark.parametrize('changes', [
    {},
    dict(a8=0.05, a9=-0.3, a11=5.0, a12=-20.0, a17=0.3, c11=0.2, c12=0.1, c14=0.3, c15=-0.5,
         c20=0.2, b9=0.03, b10=-0.1, b11=2.0, b12=-10.0, b13=0.05),
    dict(a1=-100.0, a2=700.0),        # D of Fy is 0 at 7 kN
], ids=['shipped', 'shifts+asymmetry', 'vanishing-peak'])
def test_tyre_at_a_load_is_the_readable_factors(k, changes):
    """Tyre.at_load writes the three factor functions out; it must give their numbers, bit
    for bit (repr), at every load, a lifted wheel (None) and NaN included."""
    tyre = Tyre(_with(k, **changes), cornering_scale=1.15, mu=1.0 if 'a1' in changes else 0.7)
    for fz in (-10.0, 0.0, 1e-6, 500.0, 2200.0, 3800.0, 7000.0, 30000.0, math.nan):
        got = tyre.at_load(fz)
        assert repr(got) == repr(_readable_at_load(tyre, fz)), fz
        assert got is None or len(got) == 22
    if 'a1' in changes:
        assert tyre.at_load(7000.0)[8:10] == (tyre._cy, 0.0)   # C, D of Fy: the D = 0 branch


@pytest.mark.parametrize('changes', [
    {},
    # shifts and curvature asymmetry (none in the shipped set), so every branch is taken
    dict(a8=0.05, a9=-0.3, a11=5.0, a12=-20.0, a17=0.3, c11=0.2, c12=0.1, c14=0.3, c15=-0.5,
         c20=0.2),
    # a peak factor D of Fy that vanishes at 7 kN (D = Fz (700 - 100 Fz)): the curve is Sv there
    dict(a1=-100.0, a2=700.0, a11=5.0, a12=-20.0),
    # a shape factor of Fx so small that C D rounds to 0 while D does not: linear_fx keeps |D|
    dict(b0=5e-324),
], ids=['shipped', 'shifts+asymmetry', 'vanishing-peak', 'underflowing-cd'])
def test_pure_slip_at_a_load_equals_the_readable_curves(k, changes):
    """The plant's hot path takes the tyre at a load (Tyre.at_load) and evaluates fy0_mz0_at
    (linear longitudinal model), fy0_at (the compliance steer's force) and linear_fx_at on it;
    they must be exactly fy0, mz0 and linear_fx, at any load, a lifted wheel and NaN included
    (repr: bit for bit, the sign of zero too, and NaN matches NaN)."""
    vanishing = 'a1' in changes
    # (mu = 1 there: mu scales D, and 0.7 times the coefficients would leave D ~ 1e-13 at 7 kN)
    tyre = Tyre(_with(k, **changes), cornering_scale=1.15, mu=1.0 if vanishing else 0.7)
    if vanishing:
        assert tyre._lateral(7.0)[2] == 0.0          # the D = 0 branch is taken below
    if 'b0' in changes:                              # C D of Fx is 0 at 1e-5 N, D is not
        assert tyre.at_load(1e-5)[2] == 0.0 and tyre._longitudinal(1e-8)[2] != 0.0
    for fz in (0.0, -10.0, 1e-5, 500.0, 2200.0, 3800.0, 7000.0, math.nan):
        at = tyre.at_load(fz)
        assert (at is None) == (fz <= 0.0)
        for alpha in (-0.5, -0.05, 0.0, -0.0, 0.01, 0.2, 1.2, math.nan):
            fy, mz = tyre.fy0(alpha, fz), tyre.mz0(alpha, fz)
            assert repr(tyre.fy0_mz0(alpha, fz)) == repr((fy, mz)), (fz, alpha)
            assert repr(tyre.fy0_mz0_at(alpha, at)) == repr((fy, mz)), (fz, alpha)
            assert repr(tyre.fy0_at(alpha, at)) == repr(fy), (fz, alpha)
        for kappa in (-1.0, -0.2, -0.01, 0.0, -0.0, 0.03, 0.5, math.nan):
            for c_sigma in (0.0, 8.1e4):
                assert (repr(tyre.linear_fx_at(kappa, at, c_sigma))
                        == repr(tyre.linear_fx(kappa, fz, c_sigma))), (fz, kappa, c_sigma)
