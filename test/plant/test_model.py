"""The 8-DOF plant against closed-form results (NOTES.md section 6, issue 2 "Done means").

Each test states the formula it checks. None compares with numbers produced by the model
itself except for symmetry checks, where the model is compared with its own mirror image.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_plant.driver import SteerInput
from vsc_plant.model import ALPHA, OMEGA, PHI, PSI, R, U, V, Y, LinearTyre, P
from vsc_plant.paramspec import ParameterError
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.vehicle import G, load_preset

DEG = math.pi / 180.0
KMH = 1.0 / 3.6


def make_sim(preset='sedan', *, maneuver='none', amplitude_deg=0.0, start=0.5, speed_kmh=80.0,
             speed_mode='hold', vehicle_overrides=None, **config):
    vehicle = load_preset(preset, **(vehicle_overrides or {}))
    steer = SteerInput(maneuver=maneuver, amplitude=amplitude_deg * DEG, start_time=start,
                       rise_time=0.1)
    return PlantSim(vehicle, SimConfig(**config), steer,
                    {'mode': speed_mode, 'target_kmh': speed_kmh})


def run(sim, seconds, brake=None):
    if brake is not None:
        sim.set_brake(brake)
    sim.advance(int(round(seconds / sim.config.dt)))
    return sim.state


def bicycle(vehicle, cf, cr, u):
    """Linear single-track steady-state gains (shared/reference/README.md)."""
    L = vehicle.wheelbase
    k_us = vehicle.mass / L * (vehicle.b / cf - vehicle.a / cr)
    yaw_gain = u / (L + k_us * u * u)
    return k_us, yaw_gain, u * yaw_gain


# ---- straight running -------------------------------------------------------------------
def test_straight_coasting_stays_straight():
    sim = make_sim(speed_mode='coast')
    x = run(sim, 3.0)
    for i in (V, R, PHI, P, Y, PSI):
        assert x[i] == 0.0, f'state {i} left zero: {x[i]}'
    # no resistance is modelled by default: speed is kept exactly (free-rolling wheels)
    assert x[U] == pytest.approx(80.0 * KMH, rel=1e-12)


def test_coasting_deceleration_matches_rolling_resistance_and_drag():
    """u_dot = -(f_r m g + rho/2 CdA u^2) / (m + 4 I_w / r_e^2) once the slip has settled."""
    f_r, cda = 0.012, 0.7
    sim = make_sim(speed_mode='coast', start=0.0,
                   vehicle_overrides={'rolling_resistance': f_r, 'drag_area': cda})
    run(sim, 0.5)                           # let the wheel slip settle
    u0, t0 = sim.state[U], sim.t
    run(sim, 1.0)
    u1 = sim.state[U]
    veh = sim.vehicle
    u_mean = 0.5 * (u0 + u1)
    m_eff = veh.mass + 4.0 * veh.wheel_inertia / veh.rolling_radius ** 2
    expected = -(f_r * veh.mass * G + 0.5 * 1.204 * cda * u_mean ** 2) / m_eff
    measured = (u1 - u0) / (sim.t - t0)
    assert measured == pytest.approx(expected, rel=0.01)


# ---- steady cornering -------------------------------------------------------------------
@pytest.mark.parametrize('preset', ['sedan', 'oversteer'])
def test_steady_state_gains_match_single_track_formulas(preset):
    """r/delta = u/(L + K u^2), a_y/delta = u^2/(L + K u^2), K = (m/L)(b/Cf - a/Cr), within
    0.1 % (the README quotes below 0.01 %)."""
    delta = 0.01                                             # road-wheel angle [rad]
    veh = load_preset(preset)
    sim = make_sim(preset, maneuver='constant', amplitude_deg=delta * veh.steering_ratio / DEG,
                   tyre_model='linear')
    run(sim, 6.0)
    u = sim.state[U]
    cf = 2.0 * sim.model.tyres[0].c_alpha
    cr = 2.0 * sim.model.tyres[2].c_alpha
    _, yaw_gain, ay_gain = bicycle(veh, cf, cr, u)
    out = sim.outputs()
    assert sim.state[R] / delta == pytest.approx(yaw_gain, rel=1e-3)
    assert out.ay / delta == pytest.approx(ay_gain, rel=1e-3)
    # and the linear tyres are the paper's axle stiffnesses at static load
    assert cf == pytest.approx(120_000, rel=0.01)
    assert cr == pytest.approx(84_000, rel=0.01)


@pytest.mark.parametrize('preset, roll_centres', [('sedan', (0.0, 0.0)), ('oversteer', (0.0, 0.0)),
                                                   ('sedan', (0.08, 0.25))])
def test_normal_loads_carry_the_weight_and_the_moments_of_braking_in_a_steady_turn(
        preset, roll_centres):
    """Braking at 3 m/s^2 in a steady left turn at 4 m/s^2 (the steady roll angle,
    phi = m' h a_y / (C_phi - m' g h)): the four loads sum to m g; the rear axle loses
    m h_cg |a_x| / L; and right minus left, times half the track, is the moment about the
    ground of the sprung mass's inertial force at its height above the ground (roll axis
    height plus h), its weight offset by the roll (m' g h phi), and the unsprung masses'
    inertial forces at their height."""
    veh = load_preset(preset, roll_centre_height_front=roll_centres[0],
                      roll_centre_height_rear=roll_centres[1])
    model = make_sim(preset, vehicle_overrides=dict(
        roll_centre_height_front=roll_centres[0], roll_centre_height_rear=roll_centres[1])).model
    ms, h, L = veh.sprung_mass, veh.roll_arm, veh.wheelbase
    ax, ay = -3.0, 4.0
    phi = ms * h * ay / (veh.roll_stiffness - ms * G * h)
    fl, fr, rl, rr = model.normal_loads(phi, 0.0, ax, ay)
    assert fl + fr + rl + rr == pytest.approx(veh.mass * G, rel=1e-12)
    assert rl + rr - 2.0 * veh.static_loads[2] == pytest.approx(
        veh.mass * veh.cg_height * ax / L, rel=1e-12)
    h_axis = (veh.b * roll_centres[0] + veh.a * roll_centres[1]) / L   # under the sprung CoM
    moment = (ms * ay * (h_axis + h) + ms * G * h * phi
              + (veh.unsprung_mass_front + veh.unsprung_mass_rear) * veh.unsprung_cg_height * ay)
    got = 0.5 * veh.track_front * (fr - fl) + 0.5 * veh.track_rear * (rr - rl)
    assert got == pytest.approx(moment, rel=1e-9)
    assert fr > fl and rr > rl and fl + fr > rl + rr     # outer (right) side, front loaded


def test_sedan_understeers_and_oversteer_preset_oversteers():
    """Sign of K_us = (m/L)(b/Cf - a/Cr) with the paper's axle stiffnesses (reference README)."""
    for preset, sign in (('sedan', 1.0), ('oversteer', -1.0)):
        veh = load_preset(preset)
        k_us, _, _ = bicycle(veh, 120_000.0, 84_000.0, 20.0)
        assert math.copysign(1.0, k_us) == sign
    k_sedan, _, _ = bicycle(load_preset('sedan'), 120_000.0, 84_000.0, 20.0)
    assert math.sqrt(load_preset('sedan').wheelbase / k_sedan) == pytest.approx(47.7, abs=0.3)


def test_steady_roll_angle():
    """phi = m' h a_y / (C_phi - m' g h) in steady cornering (NOTES section 6)."""
    sim = make_sim(maneuver='constant', amplitude_deg=30.0)
    run(sim, 6.0)
    veh = sim.vehicle
    ay = sim.outputs().ay
    assert ay > 3.0                         # a real corner, well inside the linear roll range
    h = veh.roll_arm
    expected = veh.sprung_mass * h * ay / (veh.roll_stiffness - veh.sprung_mass * G * h)
    assert sim.state[PHI] == pytest.approx(expected, rel=0.01)
    assert sim.state[P] == pytest.approx(0.0, abs=1e-4)


# ---- symmetry and signs -----------------------------------------------------------------
@pytest.mark.parametrize('model', ['linear', 'combined'])
def test_mirrored_steer_gives_mirrored_motion(model):
    left = make_sim(maneuver='step', amplitude_deg=80.0, longitudinal_model=model)
    right = make_sim(maneuver='step', amplitude_deg=-80.0, longitudinal_model=model)
    xl, xr = run(left, 3.0), run(right, 3.0)
    assert xl[R] > 0.1 and xl[PHI] > 0.0
    scale = {i: max(abs(xl[i]), 1e-6) for i in range(len(xl))}
    for i in (U,):
        assert xl[i] == pytest.approx(xr[i], rel=1e-9)
    for i in (V, R, PHI, P, Y, PSI):
        assert abs(xl[i] + xr[i]) <= 1e-9 * scale[i] + 1e-12
    for a, b in ((0, 1), (2, 3)):   # left wheels of one run are the right wheels of the other
        assert xl[OMEGA[a]] == pytest.approx(xr[OMEGA[b]], rel=1e-9)
        assert xl[ALPHA[a]] == pytest.approx(-xr[ALPHA[b]], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('side, sign', [('left', 1.0), ('right', -1.0)])
def test_braking_one_side_yaws_towards_it(side, sign):
    """Left wheels braked: yaw moment (t/2)(Fx_right - Fx_left) > 0, the car yaws left."""
    torque = (400.0, 0.0, 300.0, 0.0) if side == 'left' else (0.0, 400.0, 0.0, 300.0)
    sim = make_sim(speed_mode='coast', start=0.0)
    run(sim, 0.3, brake=torque)
    assert sign * sim.state[R] > 1e-3
    out = sim.outputs()
    veh = sim.vehicle
    # the track-width moment of the longitudinal forces has the sign of the yaw rate
    m_track = (0.5 * veh.track_front * (out.fx[1] - out.fx[0])
               + 0.5 * veh.track_rear * (out.fx[3] - out.fx[2]))
    assert sign * m_track > 0.0


def test_locked_wheel_stays_at_zero_spin():
    for model in ('linear', 'combined'):
        sim = make_sim(speed_mode='coast', start=0.0, longitudinal_model=model)
        sim.set_brake((2500.0, 0.0, 0.0, 0.0))
        locked_at = None
        for k in range(2000):
            sim.advance(1)
            w = sim.state[OMEGA[0]]
            assert w >= 0.0, 'a brake spun the wheel backwards'
            if w == 0.0 and locked_at is None:
                locked_at = k
            if locked_at is not None:
                assert w == 0.0, f'locked wheel moved again at step {k}'
        assert locked_at is not None and locked_at < 500
        assert all(math.isfinite(v) for v in sim.state)
        assert sim.outputs().kappa[0] == pytest.approx(-1.0)


def test_released_brake_lets_a_locked_wheel_spin_up():
    sim = make_sim(speed_mode='coast', start=0.0)
    run(sim, 0.5, brake=(2500.0, 0.0, 0.0, 0.0))
    assert sim.state[OMEGA[0]] == 0.0
    run(sim, 0.5, brake=(0.0, 0.0, 0.0, 0.0))
    u = sim.state[U]
    assert sim.state[OMEGA[0]] * sim.vehicle.rolling_radius == pytest.approx(u, rel=0.01)


# ---- rigid-body equations (no tyre forces) ------------------------------------------------
def test_free_body_roll_frequency_and_lateral_momentum():
    """With no tyre forces and no roll damping, eq. 1 at rest reduces to
    m v_dot = m' h phi_ddot and (I_x' + m' h^2) phi_ddot - m' h v_dot + (C_phi - m' g h) phi = 0,
    so m v - m' h phi_dot is conserved and the roll frequency is
    sqrt((C_phi - m' g h) / (I_x' + m' h^2 - (m' h)^2 / m))."""
    sim = make_sim(speed_kmh=0.0, speed_mode='coast', start=0.0,
                   vehicle_overrides={'roll_damping_front': 0.0, 'roll_damping_rear': 0.0})
    sim.model.replace_tyres((LinearTyre(0.0),) * 4, slip_stiffness=(0.0,) * 4)
    sim.state[PHI] = 0.02
    veh = sim.vehicle
    k = veh.sprung_mass * veh.roll_arm
    i_eff = veh.sprung_roll_inertia + veh.sprung_mass * veh.roll_arm ** 2 - k * k / veh.mass
    omega_n = math.sqrt((veh.roll_stiffness - veh.sprung_mass * G * veh.roll_arm) / i_eff)
    crossings, prev = [], sim.state[PHI]
    for _ in range(3000):
        sim.advance(1)
        x = sim.state
        assert veh.mass * x[V] - k * x[P] == pytest.approx(0.0, abs=1e-9)
        if prev > 0.0 >= x[PHI]:
            crossings.append(sim.t)
        prev = x[PHI]
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert len(crossings) >= 3
    assert period == pytest.approx(2.0 * math.pi / omega_n, rel=2e-3)
    assert math.hypot(sim.state[PHI], sim.state[P] / omega_n) == pytest.approx(0.02, rel=1e-3)


def test_a_free_body_rolling_in_a_yaw_spin_keeps_its_linear_momentum():
    """No tyre forces, no roll damping, u = 20 m/s, r = 0.5 rad/s, rolling at 0.02 rad: the
    body-axis momenta P_x = m u + m' h phi r and P_y = m v - m' h phi_dot (the sprung mass's
    lateral motion as it rolls) turn with the body, Newton's law for a free body. This holds
    the roll-yaw couplings of eq. 1 (2 m' h r phi_dot, m' h phi r_dot, m' h r^2 phi), which a
    free body at rest does not exercise."""
    sim = make_sim(speed_kmh=72.0, speed_mode='coast', start=0.0,
                   vehicle_overrides={'roll_damping_front': 0.0, 'roll_damping_rear': 0.0})
    sim.model.replace_tyres((LinearTyre(0.0),) * 4, slip_stiffness=(0.0,) * 4)
    sim.state[R], sim.state[PHI] = 0.5, 0.02
    veh = sim.vehicle
    k = veh.sprung_mass * veh.roll_arm

    def momentum(x):
        px, py = veh.mass * x[U] + k * x[PHI] * x[R], veh.mass * x[V] - k * x[P]
        c, s = math.cos(x[PSI]), math.sin(x[PSI])
        return px * c - py * s, px * s + py * c

    p0 = momentum(sim.state)
    for _ in range(20):
        run(sim, 0.1)
        p = momentum(sim.state)
        assert math.hypot(p[0] - p0[0], p[1] - p0[1]) < 1e-7 * math.hypot(*p0)
    assert abs(sim.state[PSI]) > 0.0 and abs(sim.state[P]) > 0.01   # it turned and rolled


# ---- robustness of the numerics -----------------------------------------------------------
def test_standstill_and_spin_stay_finite():
    sim = make_sim(speed_kmh=0.0, maneuver='constant', amplitude_deg=200.0, start=0.0)
    run(sim, 1.0)
    assert all(math.isfinite(v) for v in sim.state)
    sim = make_sim(maneuver='step', amplitude_deg=400.0, mu=0.3, longitudinal_model='combined')
    sim.state[V] = 15.0                       # sideslip of about 34 deg, rising
    run(sim, 5.0, brake=(0.0, 0.0, 1200.0, 1200.0))
    assert all(math.isfinite(v) for v in sim.state)


@pytest.mark.parametrize('longitudinal_model', ['linear', 'combined'])
def test_a_car_at_rest_pushed_sideways_comes_to_rest(longitudinal_model):
    """At standstill the slip angle is -v_y / v_floor (the floored speed, as in the slip and
    the relaxation rate), so the tyres act as a spring and damper on the lateral motion:
    with sigma alpha_dot = -v - v_floor alpha and m v_dot = C alpha (one axle's worth),
    v'' + (v_floor / sigma) v' + C / (m sigma) v = 0, an oscillation at a few Hz decaying at
    v_floor / (2 sigma), about 4 per second. 1 cm/s of sideways speed is below 1e-7 m/s in
    6 s (about 1e-9 here). With the true |v_x| in the slip angle any v_y gave 90 degrees, a
    relay force that kept the car dithering at 1e-4 to 1e-3 m/s."""
    sim = make_sim(speed_kmh=0.0, longitudinal_model=longitudinal_model)
    sim.state[V] = 0.01
    run(sim, 6.0)
    assert abs(sim.state[V]) < 1e-7
    assert abs(sim.state[R]) < 1e-7
    assert max(abs(sim.state[i]) for i in ALPHA) < 1e-7


# ---- parameters ---------------------------------------------------------------------------
def test_bad_vehicle_values_are_refused_with_the_parameter_named():
    with pytest.raises(ParameterError, match="vehicle.a'"):
        load_preset('sedan', a=-1.0)
    with pytest.raises(ParameterError, match='vehicle.mass'):
        load_preset('sedan', mass=float('nan'))
    with pytest.raises(ParameterError, match='vehicle.preset'):
        load_preset('truck')
    with pytest.raises(ParameterError, match='unknown'):
        load_preset('sedan', masss=1.0)


def test_bad_simulation_values_are_refused():
    with pytest.raises(ParameterError, match="'dt'"):
        SimConfig.from_params({'dt': 0.0})
    with pytest.raises(ParameterError, match="'mu'"):
        SimConfig.from_params({'mu': float('nan')})
    with pytest.raises(ParameterError, match='longitudinal_model'):
        SimConfig.from_params({'longitudinal_model': 'magic'})


# ---- accuracy of the 1 ms step ----------------------------------------------------------

@pytest.mark.parametrize('manoeuvre', ['paper_step', 'sine_with_dwell'])
def test_the_1ms_step_error_is_small_and_first_order(bench_module, manoeuvre):
    """Against a run at 1/16 ms: at 1 ms the yaw rate is within 0.5 % of its peak, and the
    error halves with the step, in the paper's step and in FMVSS 126's sine with dwell (180
    deg). Held over each step are the inputs, the normal loads and steer angles (from the
    state at its start) and the accelerations of the load transfer (a one-step lag): that
    makes the whole scheme first order, whatever the RK4 inside (README, "Accuracy of the
    step"; bench/step_accuracy.py prints the table)."""
    yaw_rates = bench_module('step_accuracy').yaw_rates
    ref = yaw_rates(0.0625e-3, 'linear', manoeuvre)
    peak = max(abs(r) for r in ref)
    err = {dt: max(abs(a - b) for a, b in zip(yaw_rates(dt, 'linear', manoeuvre), ref))
           for dt in (1e-3, 0.5e-3)}
    assert err[1e-3] < 5e-3 * peak
    assert 1.7 < err[1e-3] / err[0.5e-3] < 2.6      # first order: x2 per halving, not x16


def _rk4_amplification(z: float) -> float:
    return 1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0


def test_the_wheel_spin_rate_is_the_closed_form_and_rk4s_limit_is_refused():
    """Below the slip floor the wheels' slip relaxes at a rate between C r_e^2 / (I_w v_floor)
    (one wheel) and that plus 4 C / (m v_floor) (four alike, the body along); a dt that puts
    it beyond RK4's real-axis limit (2.785) is refused, naming both parameters and the way
    out; just inside the limit a nudged wheel at 1 m/s settles, just outside it grows, RK4's
    amplification |R(-rate dt)| being over 1 per step."""
    car = load_preset('sedan')
    sim = make_sim(speed_kmh=0.0)
    rate = sim.model.wheel_spin_rate()
    one = max(car.slip_stiffness_front, car.slip_stiffness_rear) \
        * car.rolling_radius ** 2 / car.wheel_inertia / 3.0
    assert one < rate < one + 4.0 * car.slip_stiffness_front / car.mass / 3.0
    c = np.array([car.slip_stiffness_front] * 2 + [car.slip_stiffness_rear] * 2) / 3.0
    matrix = np.diag(c * car.rolling_radius ** 2 / car.wheel_inertia) + np.outer(np.ones(4), c) \
        / car.mass                                         # s_dot = -matrix s, as eigvals say
    assert rate == pytest.approx(max(np.linalg.eigvals(matrix).real), rel=1e-12)
    dt_limit = 2.785 / rate
    with pytest.raises(ParameterError, match=r"'dt'.*'min_slip_speed'.*raise min_slip_speed"):
        make_sim(dt=1.02 * dt_limit)
    make_sim(dt=1.02 * dt_limit, min_slip_speed=3.1)      # a higher floor is accepted
    model = sim.model
    for factor, grows in ((0.98, False), (1.02, True)):
        dt = factor * dt_limit
        x = model.initial_state(1.0)                       # 1 m/s: below the floor
        x[OMEGA[0]] *= 1.001
        free = x[U] / car.rolling_radius
        nudge = x[OMEGA[0]] - free
        for _ in range(200):
            x = model.step(x, dt, 0.0, (0.0,) * 4, (0.0,) * 4, 0.0, 0.0)
        ratio = abs(x[OMEGA[0]] - x[U] / car.rolling_radius) / abs(nudge)
        assert (ratio > 1.0) is grows, (factor, ratio)
    assert abs(_rk4_amplification(-2.7853)) == pytest.approx(1.0, abs=1e-4)
