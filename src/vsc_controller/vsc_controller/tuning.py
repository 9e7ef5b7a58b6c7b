"""How the ``tuned`` Lyapunov preset was chosen: a closed-form delay analysis and a 2-DOF study.

Run ``python -m vsc_controller.tuning`` (about a minute) to reproduce the numbers below.
No rclpy here.

The loop this stack runs: the controller at 1 kHz, a yaw moment realised by braking, whose
wheel-slip dynamics (5-10 ms, NOTES section 7) the 2-DOF design model neglects. Its transport
delay (plant -> controller -> allocator -> plant) is none in lockstep, and none in real time
when the answer comes before the next tick: the plant applies the brake torque answered to
the state of t_k over [t_k, t_k+1). A late answer in real time (2.6 % of the states in one
process in the last bench run, more than half in three: README "Performance") is one sample
of delay, as in a
production ECU that applies a command computed from one sample at the next. The preset is
designed for one sample of delay, the worse case; the delay-free loop is given beside it.

Step 1, D22 from the delay (closed form). With true parameters the yaw error obeys
I_z r~_dot = -B22 r~ - D22 r~(t - T) when the feedback arrives one sample T late (the feed-
forward terms cancel up to the sampling). Sampled with a zero-order hold:

    r~_{k+1} = e^{-b T} r~_k - (d/b)(1 - e^{-b T}) r~_{k-1},    b = B22/I_z, d = D22/I_z,

whose poles are real (no ringing) iff D22 <= B22 e^{-2bT} / (4 (1 - e^{-bT})), about
I_z / (4 T) = 3.8e5 N m s/rad for the sedan at 1 kHz (B22 hardly matters). The paper's
D22 = 1e6 gives complex poles with a damping ratio of 0.23 (a 140 Hz ring: the chatter of
NOTES section 7). Without the delay its pole is real (z = 0.35) and only the slip lag makes
it ring. Adding a first-order lag tau for the unmodelled slip dynamics, :func:`loop_damping`
computes the smallest damping ratio of the sampled loop. Table (sedan, 80 km/h, T = 1 ms):

    D22 [N m s/rad]           3e4   1e5   1.5e5  2e5   3e5   1e6
    one sample of delay
      tau = 0                 1.00  1.00  1.00   1.00  1.00  0.23
      tau = 5 ms              0.89  0.77  0.61   0.50  0.37  0.03
      tau = 10 ms             0.91  0.57  0.45   0.38  0.28  0.03
      tau = 50 ms             0.59  0.34  0.28   0.23  0.18  0.04
    no delay
      tau = 0                 1.00  1.00  1.00   1.00  1.00  1.00
      tau = 5 ms              1.00  0.83  0.68   0.59  0.47  0.20
      tau = 10 ms             1.00  0.61  0.50   0.43  0.35  0.15
      tau = 50 ms             0.60  0.36  0.30   0.26  0.21  0.10

Chosen: D22 = 1e5, the largest round value with a damping ratio of at least 0.5 for any lag
up to 10 ms with one sample of delay (0.61 without; yaw-error bandwidth (B22 + D22)/I_z =
73 rad/s without lag). With a 50 ms
brake lag (or a 10 ms control period) it must come down to about 3e4, as NOTES section 7
found. D11 = 1e5 N s/m as well; it multiplies v - v_d = 0 and has no effect (v_d = v).

Step 2, Gamma from a 2-DOF study (:func:`study`). The single-track car of
:mod:`vsc_controller.sim2dof` with saturating tanh axle tyres (mu = 1), 1 kHz, one sample of
delay, without and with a 10 ms actuator lag, in three manoeuvres at 80 km/h: the paper's
step (80 deg at the steering wheel, ratio 16, 0.1 s ramp), a sine with dwell of 90 deg
(FMVSS 126 shape, 0.7 Hz) and a sum of sines (0.02 rad at 1 and 3 Hz); friction cap on,
p^(0) = 0, projection on [0, 2.5e5] N/rad. A run passes when Ur does not zig-zag (fewer than
1 % of the samples after 0.5 s where the moment reverses direction by more than 0.1 % of its
peak on two consecutive samples), no estimate reaches its upper projection bound, and adaptation
makes neither the RMS yaw-rate error (after 0.5 s) nor the peak |Ur| more than 1.5 times
worse than the same run with Gamma = 0. Result at D22 = 1e5 (pass counts of the 6 runs):

    Gamma [N/m]            1e7   1e8   1e9   1e10
    passes (of 6)           6     6     4     2

Gamma = 1e9 fails with the 10 ms lag (the estimates run up towards the bounds, the RMS
yaw error grows tenfold, the moment doubles); 1e10 fails in the step and the sine with dwell
even without lag (zig-zag, estimates on the bounds). Chosen: Gamma = 1e8 for both axles, a
decade below the first failure, as NOTES section 7 also suggests. The same study at
Gamma = 1e8 barely discriminates D22 (3e4 and 3e5 pass 6 of 6, 1e6 fails once, with the lag,
by ringing): the 2-DOF plant has no slip dynamics, which is why D22 comes from step 1.
What this gain learns: with v_d = v only the yaw row adapts, and the overall SCALE of
(Cf, Cr) is almost unobservable from it (the regressor is nearly orthogonal to p; see
:mod:`vsc_controller.lyapunov`). At 1e8 the estimates move only along the strongly excited
direction: they fit the tyre yaw moment at the desired state and act like an integral action
on the yaw error (tenfold smaller RMS error in the step than with Gamma = 0); they do not
approach the true stiffnesses (after the step, Cf^ = 15,000 and Cr^ = 2,000 N/rad). The lead
should retune both numbers on the 8-DOF plant with the same criteria.

Robustness row (printed by :func:`main`): road friction 0.5 while the controller's cap uses
mu = 1, i.e. an unreachable reference. The sine with dwell and the sum of sines pass; the
step fails: the estimates run to the bounds (projection keeps them there, as designed), the
unlimited moment grows to several 1e5 N m and the sideslip to 45-61 deg. The same run with
Gamma = 0 already reaches 42 deg: forcing an unreachable yaw rate with an unlimited moment
makes the 2-DOF car slide, whatever the gains. The friction estimate mu matters more than
the gains; projection only bounds the damage.

Projection bounds [0, 2.5e5] N/rad per axle: non-negative stiffness, and 2.5e5 is above
the axle stiffness of any passenger car on its static load (the sedan's 120,000 / 84,000).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from vsc_controller.base import make_controller
from vsc_controller.design_model import DesignModel, matrix_B
from vsc_controller import sim2dof


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series (small matrices)."""
    norm = float(np.abs(a).sum())
    s = max(0, int(math.ceil(math.log2(norm))) + 4) if norm > 0.0 else 0
    x = a / 2.0 ** s
    out = np.eye(len(a))
    term = np.eye(len(a))
    for k in range(1, 20):
        term = term @ x / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def loop_damping(d22: float, b22: float, yaw_inertia: float, dt: float = 1e-3,
                 delay: int = 1, tau: float = 0.0) -> tuple[float, float]:
    """(smallest damping ratio, spectral radius) of the sampled yaw-error loop.

    Plant I_z r~_dot = -B22 r~ + M, with M the commanded moment -D22 r~_{k-delay} held over
    each sample, through a first-order lag tau (0: none). Damping ratios are those of the
    equivalent continuous poles s = ln(z)/dt (1 for real positive z).
    """
    b = b22 / yaw_inertia
    if tau > 0.0:
        ac = np.array([[-b, 1.0 / yaw_inertia], [0.0, -1.0 / tau]])
        bc = np.array([0.0, 1.0 / tau])
    else:
        ac = np.array([[-b]])
        bc = np.array([1.0 / yaw_inertia])
    n = len(ac)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = ac * dt
    aug[:n, n] = bc * dt
    e = _expm(aug)
    ad, bd = e[:n, :n], e[:n, n]
    size = n + delay
    f = np.zeros((size, size))
    f[:n, :n] = ad
    if delay == 0:
        f[:n, 0] += -d22 * bd
    else:
        f[:n, size - 1] += -d22 * bd          # command from x0 delayed `delay` samples
        f[n, 0] = 1.0
        for j in range(1, delay):
            f[n + j, n + j - 1] = 1.0
    zeta = 1.0
    poles = np.linalg.eigvals(f)
    for z in poles:
        if abs(z) < 1e-12:
            continue
        s = np.log(complex(z)) / dt
        zeta = min(zeta, -s.real / abs(s))
    return zeta, float(max(abs(poles)))


def real_pole_limit(b22: float, yaw_inertia: float, dt: float = 1e-3) -> float:
    """Largest D22 with real poles for one sample of delay and no lag (closed form)."""
    q = math.exp(-b22 / yaw_inertia * dt)
    return b22 * q * q / (4.0 * (1.0 - q))


def zigzag_fraction(ur: np.ndarray, t: np.ndarray, t0: float = 0.5,
                    rel: float = 1e-3) -> float:
    """Fraction of samples after t0 where Ur reverses direction on two consecutive steps,
    both steps larger than ``rel`` times the peak |Ur| (1 for a period-2 chatter)."""
    d = np.diff(ur)[t[1:] > t0]
    thr = rel * max(float(np.max(np.abs(ur))), 1.0)
    big = np.abs(d) > thr
    z = (d[1:] * d[:-1] < 0.0) & big[1:] & big[:-1]
    return float(z.mean()) if z.size else 0.0


def scenarios() -> dict[str, sim2dof.Steer]:
    """The three manoeuvres of the study (road-wheel angles, ratio 16)."""
    return {
        'step80': sim2dof.ramp_step(math.radians(80.0) / 16.0, 0.2, 0.1),
        'swd90': sim2dof.sine_with_dwell(math.radians(90.0) / 16.0),
        'sines': sim2dof.sum_of_sines([0.02, 0.02], [1.0, 3.0]),
    }


def _run(model: DesignModel, steer: sim2dof.Steer, d22: float, gamma: float, tau: float,
         mu_plant: float, mu_ctrl: float, u: float, duration: float,
         cf: float, cr: float) -> dict[str, float]:
    ctl = make_controller('lyapunov', model, preset='tuned', d_r=d22, gamma_f=gamma,
                          gamma_r=gamma)
    plant = sim2dof.Plant2DOF(model, cf, cr, u, tyre='tanh', mu=mu_plant)
    run = sim2dof.simulate(ctl, plant, steer, duration, dt=1e-3, delay_steps=1, tau=tau,
                           mu=mu_ctrl)
    err = (run.r - run.r_d)[run.t > 0.5]
    p = ctl.params  # type: ignore[attr-defined]
    # running away to the upper bound is the failure mode (p^(0) = 0 sits on the lower one)
    at_bound = (float(np.max(run.cf_hat)) >= p.cf_max - 1.0
                or float(np.max(run.cr_hat)) >= p.cr_max - 1.0)
    return {'zig': zigzag_fraction(run.ur_cmd, run.t), 'rms_e': float(np.sqrt(np.mean(err ** 2))),
            'peak_ur': float(np.max(np.abs(run.ur_cmd))), 'cf': float(run.cf_hat[-1]),
            'cr': float(run.cr_hat[-1]), 'at_bound': float(at_bound and gamma > 0.0),
            'beta_max_deg': float(np.degrees(np.max(np.abs(np.arctan2(run.v, u)))))}


def study(model: DesignModel, d22_values: Iterable[float] = (1e5,),
          gammas: Sequence[float] = (1e7, 1e8, 1e9, 1e10), taus: Sequence[float] = (0.0, 0.01),
          u: float = 80.0 / 3.6, duration: float = 6.0, cf: float = 120000.0,
          cr: float = 84000.0, mu_plant: float = 1.0, mu_ctrl: float = 1.0,
          echo: bool = True) -> dict[tuple[float, float], int]:
    """The 2-DOF study of the module docstring: pass counts by (D22, Gamma)."""
    passes: dict[tuple[float, float], int] = {}
    for d22 in d22_values:
        for gamma in gammas:
            count = 0
            for name, steer in scenarios().items():
                for tau in taus:
                    args = (tau, mu_plant, mu_ctrl, u, duration, cf, cr)
                    base = _run(model, steer, d22, 0.0, *args)
                    res = _run(model, steer, d22, gamma, *args)
                    ok = (res['zig'] < 0.01 and not res['at_bound']
                          and res['rms_e'] <= 1.5 * base['rms_e'] + 1e-4
                          and res['peak_ur'] <= 1.5 * base['peak_ur'])
                    count += ok
                    if echo:
                        print(f'D22={d22:7.0e} Gamma={gamma:6.0e} {name:6s} tau={tau * 1e3:4.0f} ms'
                              f" zigzag={res['zig']:.3f} rms_e={res['rms_e']:.4f}"
                              f" (Gamma=0: {base['rms_e']:.4f}) peak|Ur|={res['peak_ur']:8.0f}"
                              f" (Gamma=0: {base['peak_ur']:6.0f}) Cf^={res['cf']:7.0f}"
                              f" Cr^={res['cr']:7.0f} beta_max={res['beta_max_deg']:5.1f} deg"
                              f" (Gamma=0: {base['beta_max_deg']:4.1f})"
                              f" {'pass' if ok else 'FAIL'}")
            passes[(d22, gamma)] = count
    return passes


def main() -> None:  # pragma: no cover - a report, run by hand
    from vsc_plant.vehicle import load_preset

    model = DesignModel.from_vehicle(load_preset('sedan'))
    u = 80.0 / 3.6
    b22 = matrix_B(model, 120000.0, 84000.0, u)[1][1]
    print(f'sedan at 80 km/h: B22 = {b22:.0f} N m s/rad, I_z = {model.yaw_inertia:.0f} kg m^2;'
          f' real poles with one sample of delay for D22 <= '
          f'{real_pole_limit(b22, model.yaw_inertia):.3g}')
    d22s = (3e4, 1e5, 1.5e5, 2e5, 3e5, 1e6)
    for delay, what in ((1, 'one sample of delay'), (0, 'no delay')):
        print(f'smallest damping ratio of the sampled loop ({what}, 1 kHz):')
        print('  D22      ' + ''.join(f'{d:8.1e}' for d in d22s))
        for tau in (0.0, 0.005, 0.01, 0.05):
            print(f'  tau={tau * 1e3:3.0f}ms ' + ''.join(
                f'{loop_damping(d, b22, model.yaw_inertia, delay=delay, tau=tau)[0]:8.2f}'
                for d in d22s))
    print('\n2-DOF study, tanh tyres, mu = 1 (pass counts by Gamma):')
    print(study(model))
    print('\nthe same at Gamma = 1e8 for other D22:')
    print(study(model, d22_values=(3e4, 3e5, 1e6), gammas=(1e8,)))
    print('\nrobustness: road mu = 0.5, controller mu = 1 (unreachable reference):')
    print(study(model, gammas=(1e8,), mu_plant=0.5, mu_ctrl=1.0))


if __name__ == '__main__':  # pragma: no cover
    main()
