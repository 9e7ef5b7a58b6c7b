"""The plant's fast path against its readable reference (performance issue, target 1).

The hot path of the 8-DOF plant is written for speed: :func:`vsc_plant.tyre.combined_at` is
:meth:`Tyre.combined` with the load's factors precomputed (:meth:`Tyre.at_load`) and the curve
written out in one body, and :meth:`VehicleModel.held`, ``_rates``, :meth:`VehicleModel.step`
and :meth:`PlantSim.advance` hoist lookups out of the loops. None of that may change a result:
every operation stays in the same order, so the results are required to be bit-identical (the
issue allows 1e-12 relative).

The reference for the model is the model written plainly: ``reference_*`` below are
``VehicleModel.normal_loads``, ``held``, ``derivatives``, ``step`` and ``PlantSim.advance``
without the hoisting, calling the readable tyre curves (``Tyre.fy0``, ``mz0``, ``combined``,
``linear_fx``) at the load; they read only the model's public constants. The numpy benchmark
model (``bench/plant_numpy.py``) is checked here too, to 1e-9.
"""
from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsc_plant.driver import SteerInput
from vsc_plant.model import (N_STATES, OMEGA, PSI, U, V, R, X, Y, PHI, P, LinearTyre, VehicleModel,
                             _at_load_is_its_own)
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.tyre import Tyre, combined_at, load_tyre_set
from vsc_plant.vehicle import load_preset


# Roll steer and compliance steer are zero in the shipped presets; these switch them on so
# that their code paths are compared too (values of the usual size: 0.1 deg/kN, 0.1 rad/rad).
STEER_ON = dict(compliance_steer_front=1.8e-6, compliance_steer_rear=-0.9e-6,
                roll_steer_front=-0.1, roll_steer_rear=0.06)


def same(a: float, b: float) -> bool:
    """Bit-identical up to the sign of zero (NaN equals NaN)."""
    return a == b or (math.isnan(a) and math.isnan(b))


# ---------------------------------------------------------------------------------------------
# Tyre: combined_at against combined
# ---------------------------------------------------------------------------------------------

_K = load_tyre_set('tno_205_60R15')
TYRES = (
    Tyre(_K),
    Tyre(_K, cornering_scale=1.153, mu=0.7),
    Tyre(_K, cornering_scale=0.8, mu=1.3),
    # shifts and curvature asymmetry, zero in the shipped set
    Tyre(dataclasses.replace(_K, a8=0.05, a9=-0.3, a11=5.0, a12=-20.0, a17=0.1, c11=0.2, c12=0.1,
                             c14=0.3, c15=-0.5, c20=-0.15, b9=0.03, b10=-0.1, b11=2.0, b12=-10.0,
                             b13=0.05)),
)
KAPPAS = (0.0, -0.0, 1e-15, -1e-15, 1e-9, -1e-9, 1e-4, -1e-4, 0.01, -0.01, 0.05, -0.05, 0.12,
          -0.12, 0.3, -0.3, 0.9, -0.9, -1.0 + 1e-9, -1.0, -1.0 - 1e-9, -1.5, -10.0, 1.0, 3.0,
          1e3, 1e9)
ALPHAS = (0.0, -0.0, 1e-15, -1e-15, 1e-6, -1e-6, 0.005, -0.005, 0.05, -0.05, 0.15, -0.15, 0.4,
          -0.4, 0.785, -0.785, 1.2, -1.2, math.pi / 2 - 1e-9, -(math.pi / 2 - 1e-9))
LOADS = (-500.0, 0.0, 1e-6, 1.0, 300.0, 2200.0, 3800.0, 4000.0, 5500.0, 9000.0, 30000.0)


def assert_at_load_equals_combined(tyre: Tyre, kappa: float, alpha: float, fz: float) -> None:
    want = tyre.combined(kappa, alpha, fz)
    got = combined_at(kappa, alpha, tyre.at_load(fz))
    assert len(got) == 3 and all(same(g, w) for g, w in zip(got, want)), (kappa, alpha, fz,
                                                                           got, want)


@pytest.mark.parametrize('tyre', TYRES, ids=('shipped', 'scaled', 'scaled-up', 'shifts'))
def test_combined_at_equals_combined_on_a_grid(tyre):
    for fz in LOADS:
        for kappa in KAPPAS:
            for alpha in ALPHAS:
                assert_at_load_equals_combined(tyre, kappa, alpha, fz)


@settings(max_examples=3000, deadline=None)
@given(kappa=st.floats(-3.0, 3.0), alpha=st.floats(-1.56, 1.56), fz=st.floats(-1000.0, 20000.0),
       which=st.integers(0, len(TYRES) - 1))
def test_combined_at_equals_combined_property(kappa, alpha, fz, which):
    assert_at_load_equals_combined(TYRES[which], kappa, alpha, fz)


def test_combined_at_propagates_nan_like_combined():
    nan = math.nan
    for tyre in TYRES:
        for args in ((nan, 0.1, 4000.0), (-0.1, nan, 4000.0), (-0.1, 0.1, nan), (nan, nan, nan)):
            assert_at_load_equals_combined(tyre, *args)


def test_linear_tyre_has_no_combined_model_either_way():
    with pytest.raises(ValueError, match='combined'):
        LinearTyre(1e5).combined_at(0.1, 0.1, 4000.0)


# ---------------------------------------------------------------------------------------------
# Model: the code before the fast path, as the reference
# ---------------------------------------------------------------------------------------------

def reference_normal_loads(m, phi, phi_dot, ax, ay):
    dl = m.lt_long * ax
    df = m.lt_kf * phi + m.lt_cf * phi_dot + m.lt_ayf * ay
    dr = m.lt_kr * phi + m.lt_cr * phi_dot + m.lt_ayr * ay
    f0, _, r0, _ = m.fz_static
    return (max(0.0, f0 - dl - df), max(0.0, f0 - dl + df),
            max(0.0, r0 + dl - dr), max(0.0, r0 + dl + dr))


def reference_held(m, x, delta, ax_held, ay_held):
    """VehicleModel.held without the hoisting: per wheel (fz, steer), from the state at the
    start of the step."""
    fz = reference_normal_loads(m, x[PHI], x[P], ax_held, ay_held)
    held = []
    for i in range(4):
        c_i = m.compliance[i]
        fy0 = m.tyres[i].fy0(x[12 + i], fz[i]) if c_i != 0.0 else 0.0
        steer = c_i * fy0 + m.roll_steer[i] * x[PHI]
        if i < 2:
            steer += delta
        held.append((fz[i], steer))
    return held


def reference_derivatives(m, x, delta, drive, brake, ax_held, ay_held, spin_dir=None,
                          held=None):
    """VehicleModel.derivatives written plainly, with the loads and steer angles ``held``
    (by default those of ``x``); returns (dx, per-wheel outputs)."""
    if spin_dir is None:
        spin_dir = VehicleModel.spin_directions(x)
    if held is None:
        held = reference_held(m, x, delta, ax_held, ay_held)
    u, v, r, phi, p = x[U], x[V], x[R], x[PHI], x[P]
    vfloor, re, inv_iw, f_rr = m.v_floor, m.re, m.inv_Iw, m.f_rr
    combined = m.combined
    sum_fx = sum_fy = sum_mz = 0.0
    dx = [0.0] * N_STATES
    per_wheel = []
    wheels = [(i, m.tyres[i], m.x_pos[i], m.y_pos[i], m.c_sigma[i], 1.0 / m.sigma[i])
              for i in range(4)]
    for i, tyre, xi, yi, c_sigma, inv_sigma in wheels:
        fzi, steer = held[i]
        alpha = x[12 + i]
        omega = x[8 + i]
        vxb = u - r * yi
        vyb = v + r * xi
        if steer != 0.0:
            cs, sn = math.cos(steer), math.sin(steer)
            vx = vxb * cs + vyb * sn
            vy = vyb * cs - vxb * sn
        else:
            cs, sn, vx, vy = 1.0, 0.0, vxb, vyb
        vabs = vx if vx >= 0.0 else -vx
        denom = vabs if vabs > vfloor else vfloor
        kappa = (omega * re - vx) / denom
        alpha_kin = -math.atan2(vy, denom)
        if combined:
            fx, fy, mz = tyre.combined(kappa, alpha, fzi)
        else:
            fx = tyre.linear_fx(kappa, fzi, c_sigma)
            fy, mz = tyre.fy0(alpha, fzi), tyre.mz0(alpha, fzi)
        dx[12 + i] = denom * inv_sigma * (alpha_kin - alpha)
        t_net = drive[i] - fx * re
        t_res = brake[i] + f_rr * fzi
        direction = spin_dir[i]
        if direction > 0:
            dx[8 + i] = (t_net - t_res) * inv_iw
        elif direction < 0:
            dx[8 + i] = (t_net + t_res) * inv_iw
        elif t_res < abs(t_net):
            dx[8 + i] = (t_net - math.copysign(t_res, t_net)) * inv_iw
        fxb = fx * cs - fy * sn
        fyb = fx * sn + fy * cs
        sum_fx += fxb
        sum_fy += fyb
        sum_mz += xi * fyb - yi * fxb + mz
        per_wheel.append((fx, fy, mz, kappa, alpha_kin, steer, brake[i]))

    q_u = sum_fx - m.drag * u * abs(u)
    q_v = sum_fy
    q_r = sum_mz
    q_phi = -m.roll_damp * p
    mm, k, Ixz = m.m, m.k, m.Ixz
    ru = q_u + mm * r * v - 2.0 * k * r * p
    rv = q_v - mm * r * u - k * r * r * phi
    rr = q_r + k * phi * r * v
    rp = q_phi + k * r * u + m.roll_r2 * r * r * phi - m.roll_spring * phi
    kphi = k * phi
    a11 = m.Iz - kphi * kphi / mm
    a22 = m.a22
    b1 = rr - kphi * ru / mm
    b2 = rp + k * rv / mm
    det = a11 * a22 - Ixz * Ixz
    r_dot = (b1 * a22 + Ixz * b2) / det
    phi_ddot = (a11 * b2 + Ixz * b1) / det
    u_dot = (ru - kphi * r_dot) / mm
    v_dot = (rv + k * phi_ddot) / mm
    psi = x[PSI]
    c, s = math.cos(psi), math.sin(psi)
    dx[X] = u * c - v * s
    dx[Y] = u * s + v * c
    dx[PSI] = r
    dx[U] = u_dot
    dx[V] = v_dot
    dx[R] = r_dot
    dx[PHI] = p
    dx[P] = phi_ddot
    fz = tuple(fzi for fzi, _ in held)
    outputs = (u_dot - r * v, v_dot + r * u, r_dot, phi_ddot, fz) + tuple(zip(*per_wheel))
    return dx, outputs


def reference_step(m, x, dt, delta, drive, brake, ax_held, ay_held):
    def f(y):
        return reference_derivatives(m, y, delta, drive, brake, ax_held, ay_held, d, held)[0]
    d = VehicleModel.spin_directions(x)
    held = reference_held(m, x, delta, ax_held, ay_held)     # loads, steer: held over the step
    k1 = f(x)
    h2 = 0.5 * dt
    k2 = f([xi + h2 * ki for xi, ki in zip(x, k1)])
    k3 = f([xi + h2 * ki for xi, ki in zip(x, k2)])
    k4 = f([xi + dt * ki for xi, ki in zip(x, k3)])
    h6 = dt / 6.0
    new = [xi + h6 * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]
    for i in OMEGA:
        old, now = x[i], new[i]
        if (old > 0.0 > now) or (old < 0.0 < now) or (old == 0.0 and k1[i] == 0.0):
            new[i] = 0.0
    new[PSI] = math.remainder(new[PSI], 2.0 * math.pi)
    return new


def reference_advance(sim, n_steps):
    """PlantSim.advance before the fast path, with reference_step."""
    dt = sim.config.dt
    x = sim.state
    for _ in range(n_steps):
        t = sim.t
        delta = sim.road_wheel_angle(t)
        sim.drive = sim.keeper.torques(t, x[U], dt, tuple(x[i] for i in OMEGA))
        x_new = reference_step(sim.model, x, dt, delta, sim.drive, sim.brake, sim.ax, sim.ay)
        sim.ax = (x_new[U] - x[U]) / dt - 0.5 * (x[R] * x[V] + x_new[R] * x_new[V])
        sim.ay = (x_new[V] - x[V]) / dt + 0.5 * (x[R] * x[U] + x_new[R] * x_new[U])
        w = sim.wheel_angles
        for j, i in enumerate(OMEGA):
            w[j] += 0.5 * dt * (x[i] + x_new[i])
        x = x_new
        sim.steps += 1
        sim.t = sim.steps * dt
    sim.state = x
    sim.wheel_angles = [math.remainder(a, 2.0 * math.pi) for a in sim.wheel_angles]


def paper_sim(longitudinal_model='combined', steer_on=False, brake=(300.0, 0.0, 150.0, 0.0),
              start_time=0.2, preset='sedan', mu=1.0):
    """The paper's scenario (80 km/h held, 80 deg step steer at the steering wheel, rise 0.1 s;
    the step comes at 0.2 s instead of 1 s so that 2 s cover the transient), with brake
    torques on two wheels so that the tyres run in combined slip."""
    vehicle = load_preset(preset, **(STEER_ON if steer_on else {}))
    sim = PlantSim(vehicle, SimConfig(longitudinal_model=longitudinal_model, mu=mu),
                   SteerInput(maneuver='step', amplitude=math.radians(80.0),
                              start_time=start_time, rise_time=0.1),
                   {'mode': 'hold', 'target_kmh': 80.0})
    sim.set_brake(brake)
    return sim


CASES = [
    pytest.param('combined', False, (300.0, 0.0, 150.0, 0.0), 'sedan', 1.0, id='combined'),
    pytest.param('combined', True, (300.0, 0.0, 150.0, 0.0), 'sedan', 1.0, id='combined-steer'),
    pytest.param('combined', True, (1500.0, 0.0, 900.0, 200.0), 'oversteer', 0.6,
                 id='combined-lock-ice'),
    pytest.param('linear', False, (300.0, 0.0, 150.0, 0.0), 'sedan', 1.0, id='linear'),
    pytest.param('linear', True, (1500.0, 0.0, 900.0, 200.0), 'sedan', 1.0, id='linear-steer'),
]


@pytest.mark.parametrize('model, steer_on, brake, preset, mu', CASES)
def test_two_seconds_of_the_paper_scenario_equal_the_reference(model, steer_on, brake, preset,
                                                               mu):
    fast = paper_sim(model, steer_on, brake, preset=preset, mu=mu)
    ref = paper_sim(model, steer_on, brake, preset=preset, mu=mu)
    for chunk in (1, 7, 92, 400, 500, 1000):          # 2000 steps = 2 s in uneven chunks
        fast.advance(chunk)
        reference_advance(ref, chunk)
        assert fast.steps == ref.steps and fast.t == ref.t
        assert all(same(a, b) for a, b in zip(fast.state, ref.state)), (fast.t, fast.state,
                                                                          ref.state)
        assert (fast.ax, fast.ay) == (ref.ax, ref.ay)
        assert fast.drive == ref.drive
        assert fast.wheel_angles == ref.wheel_angles
    assert abs(fast.state[R]) > 0.1                     # the car did turn
    # outputs() at the end state
    out = fast.outputs()
    delta = ref.road_wheel_angle(ref.t)
    _, want = reference_derivatives(ref.model, ref.state, delta, ref.drive, ref.brake, ref.ax,
                                    ref.ay)
    got = (out.ax, out.ay, out.r_dot, out.phi_ddot, out.fz, out.fx, out.fy, out.mz, out.kappa,
           out.alpha_kin, out.steer, out.brake)
    assert got == want


_MODELS: dict = {}


def _model(longitudinal_model: str, steer_on: bool) -> VehicleModel:
    key = (longitudinal_model, steer_on)
    if key not in _MODELS:
        _MODELS[key] = paper_sim(longitudinal_model, steer_on).model
    return _MODELS[key]


@settings(max_examples=300, deadline=None)
@given(data=st.data(), model=st.sampled_from(('linear', 'combined')), steer_on=st.booleans())
def test_derivatives_equal_the_reference_at_random_states(data, model, steer_on):
    m = _model(model, steer_on)
    fl = st.floats
    x = [data.draw(fl(-100.0, 100.0)), data.draw(fl(-100.0, 100.0)), data.draw(fl(-4.0, 4.0)),
         data.draw(fl(-5.0, 60.0)), data.draw(fl(-8.0, 8.0)), data.draw(fl(-2.0, 2.0)),
         data.draw(fl(-0.15, 0.15)), data.draw(fl(-1.0, 1.0))]
    x += [data.draw(st.one_of(st.just(0.0), fl(-20.0, 200.0))) for _ in range(4)]
    x += [data.draw(fl(-0.6, 0.6)) for _ in range(4)]
    delta = data.draw(fl(-0.5, 0.5))
    drive = tuple(data.draw(fl(0.0, 800.0)) for _ in range(4))
    brake = tuple(data.draw(fl(0.0, 3000.0)) for _ in range(4))
    ax, ay = data.draw(fl(-12.0, 12.0)), data.draw(fl(-12.0, 12.0))
    want, _ = reference_derivatives(m, x, delta, drive, brake, ax, ay)
    got = m.derivatives(x, delta, drive, brake, ax, ay)
    assert all(same(a, b) for a, b in zip(got, want)), (got, want)
    want = reference_step(m, x, 1e-3, delta, drive, brake, ax, ay)
    got = m.step(list(x), 1e-3, delta, drive, brake, ax, ay)
    assert all(same(a, b) for a, b in zip(got, want)), (got, want)


class _ReadableOnly:
    """A tyre with the readable interface only (fy0, fy0_mz0, linear_fx, combined; no
    at_load), as replace_tyres accepts."""

    def __init__(self, tyre):
        self.t = tyre

    def fy0(self, alpha, fz):
        return self.t.fy0(alpha, fz)

    def fy0_mz0(self, alpha, fz):
        return self.t.fy0(alpha, fz), self.t.mz0(alpha, fz)

    def linear_fx(self, kappa, fz, slip_stiffness):
        return self.t.linear_fx(kappa, fz, slip_stiffness)

    def combined(self, kappa, alpha, fz):
        return self.t.combined(kappa, alpha, fz)


@pytest.mark.parametrize('model', ['combined', 'linear'])
def test_replaced_tyres_without_the_at_load_calls_still_work(model):
    """A tyre without at_load is called with the load itself, through its readable calls."""
    fast = paper_sim(model, steer_on=True)
    ref = paper_sim(model, steer_on=True)
    fast.model.replace_tyres([_ReadableOnly(t) for t in fast.model.mf_tyres])
    fast.advance(300)
    reference_advance(ref, 300)
    assert fast.state == ref.state and abs(fast.state[R]) > 0.01


class _WetRoad(Tyre):
    """A user's variant of the MF'94 tyre by subclassing: the readable curves scaled by 0.6,
    at_load and the *_at functions inherited (they know nothing of the scaling)."""

    __slots__ = ()

    def fy0(self, alpha, fz):
        return 0.6 * super().fy0(alpha, fz)

    def mz0(self, alpha, fz):
        return 0.6 * super().mz0(alpha, fz)

    def linear_fx(self, kappa, fz, slip_stiffness):
        return 0.6 * super().linear_fx(kappa, fz, slip_stiffness)

    def combined(self, kappa, alpha, fz):
        return tuple(0.6 * f for f in super().combined(kappa, alpha, fz))


@pytest.mark.parametrize('model', ['combined', 'linear'])
def test_a_tyre_subclass_that_changes_the_readable_curves_is_not_bypassed(model):
    """The plant calls the at-load functions only where they compute the tyre's own curves:
    a subclass overriding readable ones (not at_load) gets those called, with the load, and
    the trajectory is the plainly written model's with that tyre, not the base tyre's."""
    sims = [paper_sim(model, steer_on=True) for _ in range(3)]
    for sim in sims[:2]:
        sim.model.replace_tyres([_WetRoad(t.coefficients, t.cornering_scale, t.mu)
                                 for t in sim.model.mf_tyres])
    wet, wet_ref, dry = sims
    wet.advance(300)
    reference_advance(wet_ref, 300)
    dry.advance(300)
    assert wet.state == wet_ref.state
    assert abs(wet.state[R] - dry.state[R]) > 0.01 * abs(dry.state[R])


def test_which_tyres_take_the_at_load_functions():
    """The rule behind it: a tyre whose class defines at_load, and whose subclasses change
    none of the readable curves below it. A subclass that changes something else (a repr)
    keeps the fast path, and so does one that brings its own at_load with its curves."""
    class Named(Tyre):
        __slots__ = ()

        def __repr__(self):
            return 'Named()'

    class OwnFast(_WetRoad):
        __slots__ = ()

        def at_load(self, fz):
            return super().at_load(fz)
    tyre = paper_sim().model.mf_tyres[0]
    k = (tyre.coefficients, tyre.cornering_scale, tyre.mu)
    fast = [tyre, Named(*k), OwnFast(*k), LinearTyre(8e4)]
    readable = [_WetRoad(*k), _ReadableOnly(tyre)]
    assert [_at_load_is_its_own(t) for t in fast + readable] == [True] * 4 + [False] * 2


# ---------------------------------------------------------------------------------------------
# The numpy benchmark model
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize('model, steer_on', [('combined', False), ('combined', True),
                                             ('linear', True)])
def test_numpy_model_reproduces_the_python_trajectory(model, steer_on, bench_module):
    np_bench = bench_module('plant_numpy')
    err = np_bench.trajectory_error(model, seconds=0.5,
                                    vehicle_overrides=STEER_ON if steer_on else None)
    assert err <= 1e-9, err


# ---------------------------------------------------------------------------------------------
# held(): its last result is reused only for the same arguments
# ---------------------------------------------------------------------------------------------

def test_held_is_reused_only_for_what_it_depends_on():
    """The outputs of a published state and the next step from it ask held() for the same; it
    is computed once then. Any of the nine numbers it depends on changed by one ulp gives a new
    result, equal to the plainly written one (reference_held); replace_tyres forgets it."""
    sim = paper_sim('combined', steer_on=True)
    sim.advance(300)
    m, x = sim.model, list(sim.state)
    delta, ax, ay = sim.road_wheel_angle(sim.t), sim.ax, sim.ay

    def plain(held):
        return [(fz, steer) for fz, _, steer, _, _ in held]

    first = m.held(x, delta, ax, ay)
    assert m.held(list(x), delta, ax, ay) is first
    changed = []
    for index in (PHI, P, 12, 13, 14, 15):
        y = list(x)
        y[index] = math.nextafter(y[index], math.inf)
        changed.append((y, delta, ax, ay))
    changed += [(x, math.nextafter(delta, 1.0), ax, ay), (x, delta, math.nextafter(ax, 1.0), ay),
                (x, delta, ax, math.nextafter(ay, 1.0))]
    for args in changed:
        kept = m.held(x, delta, ax, ay)                     # the original arguments kept
        assert m.held(x, delta, ax, ay) is kept
        got = m.held(*args)
        assert got is not kept and plain(got) == reference_held(m, *args), args[1:]
    again = m.held(x, delta, ax, ay)
    m.replace_tyres(m.tyres)
    assert m.held(x, delta, ax, ay) is not again
