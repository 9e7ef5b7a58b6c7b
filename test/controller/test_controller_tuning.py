"""The closed-form delay analysis behind the tuned preset, and the chatter it predicts."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_controller.design_model import matrix_B
from vsc_controller.lyapunov import LyapunovParams
from vsc_controller.tuning import loop_damping, real_pole_limit, zigzag_fraction
from vsc_controller import sim2dof
from vsc_controller.base import make_controller

from ctrl_common import CF_TRUE, CR_TRUE, U_PAPER


def test_real_pole_limit_matches_the_pole_computation(model):
    """The closed-form discriminant bound and the eigenvalues of the sampled loop agree, and
    the bound is about I_z / (4 dt)."""
    b22 = matrix_B(model, CF_TRUE, CR_TRUE, U_PAPER)[1][1]
    limit = real_pole_limit(b22, model.yaw_inertia)
    assert limit == pytest.approx(model.yaw_inertia / 4e-3, rel=0.03)
    assert loop_damping(0.99 * limit, b22, model.yaw_inertia)[0] == 1.0
    assert loop_damping(1.01 * limit, b22, model.yaw_inertia)[0] < 1.0
    # the paper's D22 = 1e6: z^2 - q z + (d/b)(1 - q) = 0, |z|^2 = (d/b)(1 - q)
    q = math.exp(-b22 / model.yaw_inertia * 1e-3)
    zeta, rho = loop_damping(1e6, b22, model.yaw_inertia)
    assert rho == pytest.approx(math.sqrt(1e6 / b22 * (1.0 - q)), rel=1e-9)
    assert zeta < 0.3
    # without the delay: z = q - (d/b)(1 - q), one real pole (lockstep's loop)
    zeta, rho = loop_damping(1e6, b22, model.yaw_inertia, delay=0)
    assert rho == pytest.approx(q - 1e6 / b22 * (1.0 - q), rel=1e-9)
    assert zeta == 1.0


def test_tuned_preset_is_damped_with_delay_and_lag(model):
    b22 = matrix_B(model, CF_TRUE, CR_TRUE, U_PAPER)[1][1]
    d22 = LyapunovParams.preset('tuned').d_r
    for tau in (0.0, 0.005, 0.01):
        assert loop_damping(d22, b22, model.yaw_inertia, tau=tau)[0] >= 0.5
    assert loop_damping(1e6, b22, model.yaw_inertia, tau=0.01)[0] < 0.1


def test_delay_makes_the_papers_gain_ring_and_not_the_tuned_one(model):
    """One sample of delay (a late answer in real time), true parameters, no adaptation:
    complex poles (D22 = 1e6) make the yaw error change sign every few samples; real positive
    poles (1e5) keep it one-signed. Without the delay (lockstep) the paper's gain has a real
    positive pole too (z = 1 - (1 - q)(1 + d/b), about 0.35) and does not ring."""
    plant = sim2dof.Plant2DOF(model, CF_TRUE, CR_TRUE, U_PAPER)
    signs = {}
    for d22, delay in ((1e5, 1), (1e6, 1), (1e6, 0)):
        ctl = make_controller('lyapunov', model, preset='paper', reference={'friction_cap': False},
                              cf0=CF_TRUE, cr0=CR_TRUE, gamma_f=0.0, gamma_r=0.0, d_r=d22)
        run = sim2dof.simulate(ctl, plant, sim2dof.constant(0.0), 0.05, dt=1e-3,
                               delay_steps=delay, r0=0.1)
        e = run.r - run.r_d
        e = e[np.abs(e) > 1e-9]
        signs[d22, delay] = int(np.sum(np.sign(e[1:]) != np.sign(e[:-1])))
    assert signs[1e5, 1] == 0
    assert signs[1e6, 1] >= 5
    assert signs[1e6, 0] == 0


def test_zigzag_metric():
    t = np.arange(2000) * 1e-3
    assert zigzag_fraction((-1.0) ** np.arange(2000), t) > 0.99
    assert zigzag_fraction(np.sin(2 * math.pi * 3 * t), t) == 0.0


def test_the_lagged_moment_acts_with_the_continuous_lags_integral(model):
    """A constant commanded moment U through the 2-DOF study's first-order lag tau: the
    moment applied over each period is the lag's mean over it, so the applied impulse up to
    t is the closed form U (t - tau (1 - exp(-t / tau))) at every sample (the lag's end value
    held over the period would give about U T / 2 more)."""
    from vsc_controller.base import ControllerOutput

    class Constant:
        def update(self, inp, dt):
            return ControllerOutput(Uv=0.0, Ur=1000.0, v_d=0.0, r_d=0.0)

    plant = sim2dof.Plant2DOF(model, CF_TRUE, CR_TRUE, U_PAPER)
    dt, tau = 1e-3, 0.01
    run = sim2dof.simulate(Constant(), plant, sim2dof.constant(0.0), 0.05, dt=dt, tau=tau)
    impulse = np.cumsum(run.ur[:-1]) * dt
    t = run.t[1:]
    assert impulse == pytest.approx(1000.0 * (t - tau * (1.0 - np.exp(-t / tau))), rel=1e-9)
