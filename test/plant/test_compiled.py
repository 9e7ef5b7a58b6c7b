"""The compiled (numba) RK4 step against the Python plant: bit-identical.

:class:`vsc_plant.compiled.CompiledModel` is :meth:`VehicleModel.step` written as one numba
kernel, every operation in the order of the Python hot path; the Python model is the
reference (itself held to the readable formulation by ``test_fast_path.py``). The results
must be bit-identical: every state element ``==`` and of the same sign (zeros included), NaN
where the reference has NaN, and the same exception type where the reference raises.

What the kernel ports from CPython (``math.hypot``, ``math.remainder``, ``math.atan2``'s
special values) is compared with the running interpreter's ``math`` module directly. The
equality tests can fail: ``test_the_comparison_detects_a_one_ulp_change`` perturbs single
constants of the kernel by one ulp and requires the trajectory comparison to notice.
"""
from __future__ import annotations

import math

import pytest

numba = pytest.importorskip('numba')

import numpy as np  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from vsc_plant import compiled  # noqa: E402
from vsc_plant.compiled import CompiledModel, py_atan2, py_hypot, py_remainder  # noqa: E402
from vsc_plant.model import (ALPHA, N_STATES, OMEGA, PHI, PSI, R, U, V,  # noqa: E402
                             LinearTyre, ModelOptions, VehicleModel)
from vsc_plant.vehicle import load_preset  # noqa: E402

# Roll and compliance steer are 0 in the presets: STEER_ON (gains of the usual size) switches
# their terms on.
from test_fast_path import STEER_ON  # noqa: E402
DT = 1e-3
N_STEPS = 4000


def same(a: float, b: float) -> bool:
    """Bit-identical, the sign of zero included; any NaN matches any NaN."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def assert_same_state(got, want, where=''):
    assert isinstance(got, list) and len(got) == N_STATES, (where, got)
    assert all(type(v) is float for v in got), (where, got)
    bad = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if not same(g, w)]
    assert not bad, (where, 'index, compiled, python:', bad)


def outcome(fn, *args):
    try:
        return fn(*args)
    except Exception as exc:          # noqa: BLE001 - compared by type below
        return exc


def assert_same_step(model, cm, x, *args, where=''):
    """One step from ``x`` on both paths: the same state, or the same exception type."""
    want = outcome(model.step, list(x), *args)
    got = outcome(cm.step, list(x), *args)
    if isinstance(want, Exception):
        assert type(got) is type(want), (where, got, want)
    else:
        assert_same_state(got, want, where)
    return want


_MODELS: dict = {}


def model_pair(preset='sedan', steer_on=False, longitudinal_model='linear', tyre_model='mf94',
               mu=1.0):
    key = (preset, steer_on, longitudinal_model, tyre_model, mu)
    if key not in _MODELS:
        m = VehicleModel(load_preset(preset, **(STEER_ON if steer_on else {})),
                         ModelOptions(longitudinal_model=longitudinal_model,
                                      tyre_model=tyre_model, mu=mu))
        _MODELS[key] = (m, CompiledModel(m))
    return _MODELS[key]


# ---------------------------------------------------------------------------------------------
# Trajectories
# ---------------------------------------------------------------------------------------------

def inputs_at(n: int):
    """Scripted inputs at step n: (delta, drive, brake, ax bias, ay bias). From 25 m/s: a
    0.15 rad step steer (saturates the tyres, the combined cases spin out), a cosine steer
    through zero (both signs of alpha), rear drive torque (kappa > 0, wheel spin on ice),
    hard braking (kappa -> -1, wheels locked by the clamp), a release (locked wheels spin up
    from exactly 0), and two stretches of large held accelerations that lift wheels (fz = 0)."""
    t = n * DT
    delta = 0.0
    if 0.2 <= t < 1.2:
        delta = 0.15 * min(1.0, (t - 0.2) / 0.05)
    elif 1.2 <= t < 2.2:
        delta = 0.15 * math.cos(2.0 * math.pi * 1.5 * (t - 1.2))
    elif t >= 3.3:
        delta = -0.1
    drive = (0.0, 0.0, 1200.0, 1200.0) if 1.0 <= t < 1.6 else (0.0, 0.0, 0.0, 0.0)
    if 2.2 <= t < 3.0:
        brake = (3000.0, 3000.0, 2000.0, 2000.0)
    elif 3.4 <= t < 3.8:
        brake = (0.0, 2500.0, 0.0, 0.0)
    else:
        brake = (0.0, 0.0, 0.0, 0.0)
    ay_bias = 30.0 if 0.5 <= t < 0.8 else 0.0
    ax_bias = -40.0 if 3.0 <= t < 3.2 else 0.0
    return delta, drive, brake, ax_bias, ay_bias


def run_trajectory(model, cm, n_steps=N_STEPS, coverage=None):
    """Both paths from the same start, each on its own state; returns the first step whose
    states differ (None if none). ``coverage`` (a dict) collects what the run went through."""
    x_py = model.initial_state(25.0)
    x_c = list(x_py)
    ax = ay = 0.0
    for n in range(n_steps):
        delta, drive, brake, ax_bias, ay_bias = inputs_at(n)
        args = (DT, delta, drive, brake, ax + ax_bias, ay + ay_bias)
        new_py = model.step(x_py, *args)
        new_c = cm.step(x_c, *args)
        if not all(same(a, b) for a, b in zip(new_c, new_py)):
            return n
        if coverage is not None:
            out = model.outputs(x_py, *args[1:])
            cov = coverage
            cov['lifted'] = cov.get('lifted', 0) + (min(out.fz) == 0.0)
            cov['kappa_max'] = max(cov.get('kappa_max', 0.0), max(out.kappa))
            cov['kappa_min'] = min(cov.get('kappa_min', 0.0), min(out.kappa))
            cov['alpha_max'] = max(cov.get('alpha_max', 0.0), max(x_py[i] for i in ALPHA))
            cov['alpha_min'] = min(cov.get('alpha_min', 0.0), min(x_py[i] for i in ALPHA))
            cov['clamped'] = cov.get('clamped', 0) + sum(
                1 for i in OMEGA if x_py[i] != 0.0 and new_py[i] == 0.0)
            cov['held_locked'] = cov.get('held_locked', 0) + sum(
                1 for i in OMEGA if x_py[i] == 0.0 and new_py[i] == 0.0)
        ax = (new_py[U] - x_py[U]) / DT - 0.5 * (x_py[R] * x_py[V] + new_py[R] * new_py[V])
        ay = (new_py[V] - x_py[V]) / DT + 0.5 * (x_py[R] * x_py[U] + new_py[R] * new_py[U])
        x_py, x_c = new_py, new_c
    if coverage is not None:
        coverage['final'] = x_py
    return None


TRAJECTORY_CASES = [
    pytest.param(preset, steer_on, lm, tm, mu, id=f'{preset}-{lm}-{tm}-mu{mu}'
                 + ('-steer' if steer_on else ''))
    for preset in ('sedan', 'oversteer')
    for steer_on in (False, True)
    for lm, tm, mu in (('linear', 'mf94', 1.0), ('linear', 'mf94', 0.4),
                       ('combined', 'mf94', 1.0), ('combined', 'mf94', 0.4),
                       ('linear', 'linear', 1.0))
]


@pytest.mark.parametrize('preset, steer_on, longitudinal_model, tyre_model, mu',
                         TRAJECTORY_CASES)
def test_trajectory_is_bit_identical_to_the_python_model(preset, steer_on, longitudinal_model,
                                                         tyre_model, mu):
    model, cm = model_pair(preset, steer_on, longitudinal_model, tyre_model, mu)
    cov: dict = {}
    first = run_trajectory(model, cm, coverage=cov)
    assert first is None, f'compiled and Python states differ first after step {first}'
    # the run went where it was meant to
    assert all(math.isfinite(v) for v in cov['final'])
    assert cov['lifted'] > 0                           # a wheel with fz = 0
    assert cov['kappa_max'] > 0.05 and cov['kappa_min'] < 0.0
    assert cov['alpha_max'] > 0.05 and cov['alpha_min'] < -0.05
    if tyre_model == 'mf94':
        assert max(cov['alpha_max'], -cov['alpha_min']) > 0.18   # past the Fy peak
        assert cov['clamped'] > 0                      # the wheel-lock clamp acted
        assert cov['held_locked'] > 0                  # ... and held a wheel at exactly 0
    if steer_on:
        assert any(model.compliance) and any(model.roll_steer)


PERTURBATIONS = [          # (table, index, relative change; 0: the next float up)
    ('body', compiled.B_M, 0.0),
    ('body', compiled.B_LT_KF, 0.0),
    ('body', compiled.B_DEG, 0.0),
    ('wheels', (2, compiled.W_X), 0.0),
    ('wheels', (1, compiled.W_INV_SIGMA), 0.0),
    # compliance steer adds ~1e-3 rad to a steer angle of ~0.1: one ulp of the gain is lost
    # in the rounding of the sum, 1e-9 is not
    ('wheels', (0, compiled.W_COMPL), 1e-9),
    ('tyres', (0, compiled.T_KY), 0.0),
    # one ulp of E's load term: at FL's loads (one per step, the same in its four stages)
    # E = a6' Fz + a7' rounds to the same value in 1.5 s, at FR's it does not (found when the
    # loads came to be held over the step; the one-ulp test stays on the wheel where it shows)
    ('tyres', (1, compiled.T_EYP1), 0.0),
    # Fx here is either tiny (free rolling) or deep in saturation (spin, lock): one ulp of
    # its stiffness changes nothing in 1.5 s, in the Python model too; 1e-9 does
    ('tyres', (3, compiled.T_KX1), 1e-9),
]


@pytest.mark.parametrize('table, index, rel', PERTURBATIONS,
                         ids=[f'{t}{i}' for t, i, _ in PERTURBATIONS])
def test_the_comparison_detects_a_one_ulp_change(table, index, rel):
    """The equality test has teeth: one constant of the kernel one ulp off is noticed."""
    model, _ = model_pair('sedan', True, 'combined', 'mf94', 1.0)
    cm = CompiledModel(model)
    arr = getattr(cm, table)
    arr[index] = arr[index] * (1.0 + rel) if rel else np.nextafter(arr[index], np.inf)
    assert run_trajectory(model, cm, n_steps=1500) is not None


# ---------------------------------------------------------------------------------------------
# Single steps: edge cases
# ---------------------------------------------------------------------------------------------

EDGE_MODELS = [pytest.param('linear', False, 'mf94', id='linear'),
               pytest.param('combined', True, 'mf94', id='combined-steer'),
               pytest.param('combined', False, 'mf94', id='combined'),
               pytest.param('linear', True, 'linear', id='linear-tyre-steer')]


def cornering_state(model):
    """A state with every term active: cornering, rolled, slipping, wheels at various spins."""
    x = model.initial_state(20.0)
    x[V], x[R], x[PHI], x[7] = -0.8, 0.35, 0.03, 0.1
    x[PSI] = 0.7
    for j, i in enumerate(OMEGA):
        x[i] *= (1.05, 0.9, 0.6, 1.2)[j]
    for j, i in enumerate(ALPHA):
        x[i] = (0.06, 0.05, -0.04, 0.2)[j]
    return x


@pytest.mark.parametrize('longitudinal_model, steer_on, tyre_model', EDGE_MODELS)
def test_nan_propagates_like_the_python_model(longitudinal_model, steer_on, tyre_model):
    model, cm = model_pair('sedan', steer_on, longitudinal_model, tyre_model)
    base = cornering_state(model)
    args = (DT, 0.05, (0.0, 0.0, 300.0, 300.0), (500.0, 0.0, 200.0, 0.0), -1.0, 3.0)
    nan = math.nan
    n_nan = 0
    for i in range(N_STATES):
        x = list(base)
        x[i] = nan
        want = assert_same_step(model, cm, x, *args, where=f'x[{i}] = nan')
        n_nan += isinstance(want, list) and any(math.isnan(v) for v in want)
    for j in range(len(args)):
        for k in (range(4) if isinstance(args[j], tuple) else (None,)):
            a = list(args)
            if k is None:
                a[j] = nan
            else:
                a[j] = tuple(nan if kk == k else v for kk, v in enumerate(args[j]))
            want = assert_same_step(model, cm, base, *a, where=f'input {j}[{k}] = nan')
            n_nan += isinstance(want, list) and any(math.isnan(v) for v in want)
    assert n_nan > 20                                  # NaN did get through to the states


@pytest.mark.parametrize('longitudinal_model, steer_on, tyre_model', EDGE_MODELS)
def test_infinities_give_the_same_state_or_the_same_exception(longitudinal_model, steer_on,
                                                              tyre_model):
    model, cm = model_pair('sedan', steer_on, longitudinal_model, tyre_model)
    base = cornering_state(model)
    args = (DT, 0.05, (0.0, 0.0, 300.0, 300.0), (500.0, 0.0, 200.0, 0.0), -1.0, 3.0)
    raised = 0
    for i in range(N_STATES):
        for inf in (math.inf, -math.inf):
            x = list(base)
            x[i] = inf
            raised += isinstance(assert_same_step(model, cm, x, *args, where=f'x[{i}] = {inf}'),
                                 Exception)
    x = list(base)
    x[PSI] = math.inf                                  # cos(inf): ValueError in both
    assert isinstance(assert_same_step(model, cm, x, *args), ValueError)
    assert raised > 0


@pytest.mark.parametrize('longitudinal_model, steer_on, tyre_model', EDGE_MODELS)
def test_a_wheel_at_exactly_zero_spin_is_held_locked(longitudinal_model, steer_on, tyre_model):
    model, cm = model_pair('sedan', steer_on, longitudinal_model, tyre_model)
    x = cornering_state(model)
    x[OMEGA[0]] = 0.0                                  # FL stopped
    x[OMEGA[3]] = -0.0                                 # RR stopped, negative zero
    # (1e5 N m: more than the unsaturated linear tyre's Fx r_e at kappa = -1)
    held = (DT, 0.05, (0.0,) * 4, (1e5, 0.0, 0.0, 1e5), 0.0, 0.0)
    new = assert_same_step(model, cm, x, *held)
    assert new[OMEGA[0]] == 0.0 and new[OMEGA[3]] == 0.0
    # without the brake the road spins it up again: the direction-0 branch
    free = (DT, 0.05, (0.0,) * 4, (0.0,) * 4, 0.0, 0.0)
    new = assert_same_step(model, cm, x, *free)
    if tyre_model == 'mf94':
        assert new[OMEGA[0]] != 0.0
    # a wheel spinning backwards (kappa < -1, direction -1) and one about to reverse
    x[OMEGA[1]] = -5.0
    x[OMEGA[2]] = 1e-3
    assert_same_step(model, cm, x, DT, 0.05, (0.0,) * 4, (3000.0,) * 4, 0.0, 0.0)
    assert_same_step(model, cm, x, DT, 0.05, (200.0, -400.0, 0.0, 0.0), (0.0,) * 4, 0.0, 0.0)


def test_psi_is_wrapped_like_math_remainder_in_the_step():
    model, cm = model_pair('sedan', False, 'combined', 'mf94')
    for psi0, r in ((math.pi - 1e-5, 1.0), (-math.pi + 1e-5, -1.0), (math.pi, 0.0),
                    (-math.pi, 0.0), (3.0 * math.pi, 0.0), (1e6, 0.5), (-0.0, 0.0)):
        x = model.initial_state(20.0)
        x[PSI], x[R] = psi0, r
        new = assert_same_step(model, cm, x, DT, 0.0, (0.0,) * 4, (0.0,) * 4, 0.0, 0.0,
                               where=psi0)
        assert -math.pi <= new[PSI] <= math.pi


_fl = st.floats


@settings(max_examples=300, deadline=None)
@given(data=st.data(), which=st.sampled_from([p.values for p in EDGE_MODELS]))
def test_random_states_step_like_the_python_model(data, which):
    longitudinal_model, steer_on, tyre_model = which
    model, cm = model_pair('oversteer', steer_on, longitudinal_model, tyre_model)
    x = [data.draw(_fl(-100.0, 100.0)), data.draw(_fl(-100.0, 100.0)),
         data.draw(_fl(-4.0, 4.0)), data.draw(_fl(-5.0, 60.0)), data.draw(_fl(-8.0, 8.0)),
         data.draw(_fl(-2.0, 2.0)), data.draw(_fl(-0.15, 0.15)), data.draw(_fl(-1.0, 1.0))]
    x += [data.draw(st.one_of(st.just(0.0), _fl(-20.0, 200.0))) for _ in range(4)]
    x += [data.draw(_fl(-0.6, 0.6)) for _ in range(4)]
    delta = data.draw(_fl(-0.5, 0.5))
    drive = tuple(data.draw(_fl(-800.0, 800.0)) for _ in range(4))
    brake = tuple(data.draw(_fl(0.0, 3000.0)) for _ in range(4))
    ax, ay = data.draw(_fl(-40.0, 40.0)), data.draw(_fl(-40.0, 40.0))
    assert_same_step(model, cm, x, DT, delta, drive, brake, ax, ay)


# ---------------------------------------------------------------------------------------------
# The CPython math ports
# ---------------------------------------------------------------------------------------------

@numba.njit
def _hypot_many(a, b):
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = py_hypot(a[i], b[i])
    return out


@numba.njit
def _remainder_many(a, y):
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = py_remainder(a[i], y)
    return out


def _bits_equal(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    both_nan = np.isnan(got) & np.isnan(want)
    return both_nan | ((got == want) & (np.signbit(got) == np.signbit(want)))


def _hypot_sample():
    rng = np.random.default_rng(20240611)
    n = 100_000
    sign = rng.choice([-1.0, 1.0], n)
    scale = np.exp2(rng.uniform(-1070.0, 1000.0, n))
    a = np.concatenate([
        rng.uniform(-3.0, 3.0, n),                                      # kappa, tan(alpha)
        rng.uniform(-1.5, 1.0, n), np.exp2(rng.uniform(-1074.0, 1023.0, n)) * sign,
        scale * rng.uniform(0.5, 1.0, n), rng.uniform(-1.0, 1.0, n) * 1e-310,
        [0.0, -0.0, 3.0, 1e-12, math.inf, -math.inf, math.nan, math.inf, 5e-324, 1.7e308]])
    b = np.concatenate([
        rng.uniform(-3.0, 3.0, n), np.tan(rng.uniform(-1.5, 1.5, n)),
        np.exp2(rng.uniform(-1074.0, 1023.0, n)), scale * rng.uniform(-1e-3, 1.0, n),
        rng.uniform(-1.0, 1.0, n) * 1e-312,
        [0.0, 0.0, 4.0, -1e-13, 1.0, math.nan, 2.0, math.nan, 5e-324, 1.7e308]])
    return a, b


def test_hypot_port_equals_math_hypot():
    a, b = _hypot_sample()
    want = np.array([math.hypot(p, q) for p, q in zip(a.tolist(), b.tolist())])
    got = _hypot_many(a, b)
    ok = _bits_equal(got, want)
    bad = np.nonzero(~ok)[0][:5]
    assert ok.all(), [(a[i].hex(), b[i].hex(), got[i].hex(), want[i].hex()) for i in bad]


def test_libm_hypot_differs_from_cpythons_on_the_sample():
    """Why the kernel carries the port: libm's hypot (what numba's math.hypot calls) is not
    CPython's. If this platform's libm agrees everywhere, the port is harmless: skip."""
    a, b = _hypot_sample()
    want = np.array([math.hypot(p, q) for p, q in zip(a.tolist(), b.tolist())])
    with np.errstate(over='ignore'):
        n_diff = int((~_bits_equal(np.hypot(a, b), want)).sum())
    if n_diff == 0:
        pytest.skip('libm hypot equals CPython math.hypot on the whole sample')
    assert n_diff > 0


def test_remainder_port_equals_math_remainder():
    rng = np.random.default_rng(7)
    n = 100_000
    pi = math.pi
    xs = np.concatenate([
        rng.uniform(-20.0, 20.0, n),
        np.exp2(rng.uniform(-1074.0, 1023.0, n)) * rng.choice([-1.0, 1.0], n),
        [k * pi for k in range(-2001, 2002)],                        # multiples of pi: halfway
        [math.nextafter(k * pi, math.inf) for k in range(-2001, 2002, 2)],
        [math.nextafter(k * pi, -math.inf) for k in range(-2001, 2002, 2)],
        [0.0, -0.0, pi, -pi, 3.0 * pi, -3.0 * pi, 5.0 * pi, 7.0 * pi, 2.0 * pi, -2.0 * pi,
         5e-324, -5e-324, 2.2250738585072014e-308, 1e300, -1e300, 1.7976931348623157e308,
         -1.7976931348623157e308, 1e16, 2.0 ** 53, math.nan]])
    want = np.array([math.remainder(v, 2.0 * pi) for v in xs.tolist()])
    got = _remainder_many(xs, 2.0 * pi)
    ok = _bits_equal(got, want)
    bad = np.nonzero(~ok)[0][:5]
    assert ok.all(), [(xs[i].hex(), got[i].hex(), want[i].hex()) for i in bad]
    # ties: pi and 3 pi (exact in binary) go to the even multiple as in CPython
    assert py_remainder(pi, 2.0 * pi) == pi and py_remainder(3.0 * pi, 2.0 * pi) == -pi
    for y in (1.0, -2.5, 1e-300, 5e-324, math.inf, -math.inf):
        for x in (0.0, -0.0, 1.5, -7.25, 1e308, 5e-324, math.inf, math.nan):
            want_x = outcome(math.remainder, x, y)
            got_x = outcome(py_remainder, x, y)
            if isinstance(want_x, Exception):
                assert type(got_x) is type(want_x), (x, y)
            else:
                assert same(got_x, want_x), (x, y, got_x, want_x)


def test_atan2_special_values_equal_math_atan2():
    values = (0.0, -0.0, 1e-300, -1e-300, 1.0, -1.0, 3.5, -3.5, 1e300, -1e300, math.inf,
              -math.inf, math.nan)
    for y in values:
        for x in values:
            assert same(py_atan2(y, x), math.atan2(y, x)), (y, x)


# ---------------------------------------------------------------------------------------------
# Construction
# ---------------------------------------------------------------------------------------------

def test_constructor_refuses_a_stub_tyre():
    class StubTyre:
        def fy0(self, alpha, fz):
            return 0.0

        def fy0_mz0(self, alpha, fz):
            return 0.0, 0.0

        def linear_fx(self, kappa, fz, slip_stiffness):
            return 0.0

    model = VehicleModel(load_preset('sedan'))
    model.replace_tyres([StubTyre()] * 4)
    with pytest.raises(TypeError, match='StubTyre'):
        CompiledModel(model)
    with pytest.raises(TypeError, match='VehicleModel'):
        CompiledModel(object())


def test_linear_tyres_with_combined_slip_are_refused_like_the_python_model():
    model = VehicleModel(load_preset('sedan'),
                         ModelOptions(longitudinal_model='combined', tyre_model='linear'))
    with pytest.raises(ValueError, match='combined'):
        CompiledModel(model)
    with pytest.raises(ValueError, match='combined'):
        model.step(model.initial_state(20.0), DT, 0.0, (0.0,) * 4, (0.0,) * 4, 0.0, 0.0)


def test_every_tyre_index_names_its_field():
    names = [n for n in dir(compiled) if n.startswith('T_') and n != 'T_C_ALPHA']
    assert len(names) == len(compiled.TYRE_FIELDS)
    for name in names:
        assert compiled.TYRE_FIELDS[getattr(compiled, name)] == '_' + name[2:].lower(), name


def test_constants_are_copied_from_the_model_and_its_tyres():
    model, cm = model_pair('oversteer', True, 'linear', 'mf94', 0.4)
    assert cm.model is model and cm.warm_up_seconds is not None
    assert cm.tyres.shape == (4, len(compiled.TYRE_FIELDS))
    assert cm.wheels.shape == (4, len(compiled.WHEEL_FIELDS))
    assert cm.body.shape == (len(compiled.BODY_FIELDS),)
    for i, tyre in enumerate(model.tyres):
        assert cm.tyres[i].tolist() == [getattr(tyre, f) for f in compiled.TYRE_FIELDS]
    assert cm.wheels[:, compiled.W_X].tolist() == list(model.x_pos)
    assert cm.wheels[:, compiled.W_FRONT].tolist() == [1.0, 1.0, 0.0, 0.0]
    assert cm.body[compiled.B_COMBINED] == 0.0 and cm.body[compiled.B_M] == model.m
    lin, _ = model_pair('sedan', False, 'linear', 'linear')
    cm_lin = CompiledModel(lin, warm_up=False)
    assert cm_lin.warm_up_seconds is None
    assert cm_lin.wheels[:, compiled.W_LINEAR].tolist() == [1.0] * 4
    assert cm_lin.tyres[:, compiled.T_C_ALPHA].tolist() == [t.c_alpha for t in lin.tyres]
    assert all(isinstance(t, LinearTyre) for t in lin.tyres)


def test_plant_sim_on_the_numba_backend_runs_the_same_as_on_python():
    from vsc_plant.driver import SteerInput
    from vsc_plant.sim import PlantSim, SimConfig
    car = load_preset('sedan', **STEER_ON)
    sims = [PlantSim(car, SimConfig(longitudinal_model='combined', mu=0.6, backend=b),
                     SteerInput(maneuver='sine_with_dwell', amplitude=math.radians(200.0),
                                start_time=0.1), {'mode': 'hold'})
            for b in ('python', 'numba')]
    assert isinstance(sims[1].stepper, CompiledModel) and sims[0].stepper is sims[0].model
    for k in range(1500):
        for sim in sims:
            sim.set_brake((0.0, 900.0, 0.0, 400.0) if k > 300 else (0.0,) * 4)
            sim.advance(2)
        assert sims[1].state == sims[0].state
        assert sims[1].wheel_angles == sims[0].wheel_angles
        assert sims[1].drive == sims[0].drive


def test_numba_backend_without_numba_is_refused_by_name(monkeypatch):
    import sys

    from vsc_plant.paramspec import ParameterError
    from vsc_plant.sim import PlantSim, SimConfig
    monkeypatch.setitem(sys.modules, 'vsc_plant.compiled', None)    # import fails
    with pytest.raises(ParameterError, match="'backend'.*numba"):
        PlantSim(load_preset('sedan'), SimConfig(backend='numba'))
