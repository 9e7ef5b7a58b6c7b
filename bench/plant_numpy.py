"""The 8-DOF plant written with small numpy arrays, against the pure-Python model.

The performance issue asks for the cost of one 1 ms RK4 step "and also the ratio to the same
model written with small numpy arrays". This is that model, written the way a numpy user would
write it: the state is one length-16 array, per-wheel quantities (loads, slips, forces, steer
angles) are length-4 arrays, the tyre curves are numpy ufuncs over the four wheels at once,
per-wheel branches are ``np.where`` (both sides evaluated), and the RK4 stages are array
expressions. The body equations (eq. 1) are scalar; they run on the numpy scalars the state
array hands out. It is not tuned either way (no ``tolist()``, no preallocated buffers, no
``out=`` arguments).

It reuses the parameter objects of :class:`vsc_plant.model.VehicleModel` (geometry, inertia and
load-transfer constants, and each wheel's :class:`~vsc_plant.tyre.Tyre`: its MF94 coefficient
set, cornering_scale and mu), and evaluates the Magic Formula '94 from the formula table of
:mod:`vsc_plant.tyre`, so it also checks the pure-Python model independently: a 1 s run of the
benchmark scenario must agree with it to 1e-9 (relative to each state's range), or this script
stops before timing.

Both are timed in one run with the same driver loop (:meth:`PlantSim.advance`; only the model
object and the state type differ), best of several interleaved repeats.

    .venv/bin/python bench/plant_numpy.py [--model combined|linear] [--steps N] [--repeats N]

For bench/run_bench.py: ``from plant_numpy import compare; compare()`` returns
``{'numpy_us': ..., 'python_us': ..., 'ratio': ...}`` (ratio = numpy / pure Python).
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from vsc_plant.driver import SteerInput
from vsc_plant.model import VehicleModel
from vsc_plant.sim import PlantSim, SimConfig
from vsc_plant.tyre import KN_PER_N, PERCENT_PER_UNIT, Tyre
from vsc_plant.vehicle import load_preset

DEG_PER_RAD = 180.0 / math.pi
SLIP_FLOOR = 1.0e-12          # as vsc_plant.tyre._SLIP_FLOOR
DRIVE_SIGMA_FLOOR = 1.0e-3    # as vsc_plant.tyre._DRIVE_SIGMA_FLOOR
TOLERANCE = 1e-9


# ---- Magic Formula '94, vectorised over the wheels ------------------------------------------

def magic(slip, factors):
    """y = D sin(C atan(B x - E (B x - atan(B x)))) + Sv, x = slip + Sh, B = BCD/(C D),
    E = E0 (1 - asym sgn x)."""
    bcd, c, d, e0, asym, sh, sv = factors
    x = slip + sh
    bx = bcd / (c * d) * x
    e = e0 * (1.0 - asym * np.sign(x))
    return d * np.sin(c * np.arctan(bx - e * (bx - np.arctan(bx)))) + sv


class NumpyTyres:
    """The four tyres' MF94 curves at gamma = 0, coefficient arrays over the wheels."""

    def __init__(self, tyres: tuple[Tyre, ...]) -> None:
        for name in [f'a{i}' for i in range(18)] + [f'c{i}' for i in range(21)] + \
                [f'b{i}' for i in range(14)]:
            setattr(self, name, np.array([getattr(t.coefficients, name) for t in tyres]))
        self.lam = np.array([t.cornering_scale for t in tyres])
        self.mu = np.array([t.mu for t in tyres])

    def lateral(self, fz):            # Fy factors, fz in kN
        return (self.lam * self.a3 * np.sin(2.0 * np.arctan(fz / self.a4)),
                self.a0, self.mu * fz * (self.a1 * fz + self.a2),
                self.a6 * fz + self.a7, self.a17,
                self.a8 * fz + self.a9, self.mu * (self.a11 * fz + self.a12))

    def aligning(self, fz):           # Mz factors
        return ((self.c3 * fz ** 2 + self.c4 * fz) * np.exp(-self.c5 * fz),
                self.c0, self.mu * (self.c1 * fz ** 2 + self.c2 * fz),
                self.c7 * fz ** 2 + self.c8 * fz + self.c9, self.c20,
                self.c11 * fz + self.c12, self.mu * (self.c14 * fz + self.c15))

    def longitudinal(self, fz):       # Fx factors
        return ((self.b3 * fz ** 2 + self.b4 * fz) * np.exp(-self.b5 * fz),
                self.b0, self.mu * (self.b1 * fz ** 2 + self.b2 * fz),
                self.b6 * fz ** 2 + self.b7 * fz + self.b8, self.b13,
                self.b9 * fz + self.b10, self.mu * (self.b11 * fz + self.b12))

    def at_load(self, fz):
        """The tyres at loads ``fz`` [N] (held over a step, as the Python model's
        Tyre.at_load): which wheels carry load, and the factors of Fy, Mz and Fx. Lifted wheels
        get their factors at 1 kN; their forces are zeroed."""
        fz_kn = fz * KN_PER_N
        live = fz_kn > 0.0
        fz_kn = np.where(live, fz_kn, 1.0)
        limit = np.abs(self.mu * (self.b1 * fz_kn ** 2 + self.b2 * fz_kn))
        return (live, self.lateral(fz_kn), self.aligning(fz_kn), self.longitudinal(fz_kn),
                limit)

    @staticmethod
    def fy0(alpha, at):
        live, lateral, _, _, _ = at
        return np.where(live, magic(alpha * DEG_PER_RAD, lateral), 0.0)

    @staticmethod
    def fy0_mz0(alpha, at):
        live, lateral, aligning, _, _ = at
        a = alpha * DEG_PER_RAD
        return (np.where(live, magic(a, lateral), 0.0),
                np.where(live, magic(a, aligning), 0.0))

    @staticmethod
    def linear_fx(kappa, at, slip_stiffness):
        live, _, _, _, limit = at
        return np.where(live, np.clip(slip_stiffness * kappa, -limit, limit), 0.0)

    @staticmethod
    def combined(kappa, alpha, at):
        """Similarity method with theoretical slip (vsc_plant.tyre.Tyre.combined)."""
        live, lateral, aligning, longitudinal, _ = at
        q = np.maximum(1.0 + kappa, 0.0)
        t = np.tan(alpha)
        h = np.maximum(np.hypot(kappa, t), SLIP_FLOOR)
        # driving branch floored at 1e-3 q; max(q, 1) = q there and keeps the (unused) value
        # finite on braking wheels
        kappa_eq = np.where(kappa < 0.0, -h / (q + h),
                            h / np.maximum(q - h, DRIVE_SIGMA_FLOOR * np.maximum(q, 1.0)))
        a = np.arctan2(h, q) * DEG_PER_RAD
        alpha_eq = np.where(t < 0.0, -a, a)
        wy = np.abs(t) / h
        fx = np.abs(kappa) / h * magic(kappa_eq * PERCENT_PER_UNIT, longitudinal)
        fy = wy * magic(alpha_eq, lateral)
        mz = wy * magic(alpha_eq, aligning)
        return np.where(live, fx, 0.0), np.where(live, fy, 0.0), np.where(live, mz, 0.0)


# ---- the 8-DOF model ------------------------------------------------------------------------

class NumpyModel:
    """VehicleModel's derivatives and RK4 step on numpy arrays (state of length 16)."""

    def __init__(self, model: VehicleModel) -> None:
        if model.tyres is not model.mf_tyres:
            raise NotImplementedError('only the Magic Formula tyres are written with numpy')
        self.combined = model.combined
        self.tyres = NumpyTyres(model.mf_tyres)
        self.x_pos = np.array(model.x_pos)
        self.y_pos = np.array(model.y_pos)
        self.c_sigma = np.array(model.c_sigma)
        self.inv_sigma = 1.0 / np.array(model.sigma)
        self.roll_steer = np.array(model.roll_steer)
        self.compliance = np.array(model.compliance)
        self.compliance_on = bool(np.any(self.compliance != 0.0))
        self.front = np.array([1.0, 1.0, 0.0, 0.0])
        self.fz_static = np.array(model.fz_static)
        self.side = np.array([-1.0, 1.0, -1.0, 1.0])       # lateral transfer: left -, right +
        self.axle = np.array([-1.0, -1.0, 1.0, 1.0])       # longitudinal transfer: front -, rear +
        for name in ('m', 'k', 'Iz', 'Ixz', 'a22', 'roll_r2', 'roll_spring', 'roll_damp', 'drag',
                     'f_rr', 're', 'inv_Iw', 'lt_long', 'lt_kf', 'lt_cf', 'lt_ayf', 'lt_kr',
                     'lt_cr', 'lt_ayr', 'v_floor'):
            setattr(self, name, getattr(model, name))

    def normal_loads(self, phi, phi_dot, ax, ay):
        df = self.lt_kf * phi + self.lt_cf * phi_dot + self.lt_ayf * ay
        dr = self.lt_kr * phi + self.lt_cr * phi_dot + self.lt_ayr * ay
        lateral = np.array([df, df, dr, dr])
        return np.maximum(0.0, self.fz_static + self.axle * (self.lt_long * ax)
                          + self.side * lateral)

    def held(self, x, delta, ax_held, ay_held):
        """Loads, tyres at the loads and steer angles, held over a step (VehicleModel.held)."""
        fz = self.normal_loads(x[6], x[7], ax_held, ay_held)
        at = self.tyres.at_load(fz)
        # roll and compliance steer (eq. 4), compliance on the pure-slip Fy
        fy0 = self.tyres.fy0(x[12:16], at) if self.compliance_on else 0.0
        steer = self.compliance * fy0 + self.roll_steer * x[6] + self.front * delta
        return fz, at, np.cos(steer), np.sin(steer)

    def derivatives(self, x, drive, brake, held, spin_dir):
        u, v, r, phi, p = x[3:8]
        omega, alpha = x[8:12], x[12:16]
        fz, at, cs, sn = held
        tyres = self.tyres
        vxb = u - r * self.y_pos
        vyb = v + r * self.x_pos
        vx = vxb * cs + vyb * sn
        vy = vyb * cs - vxb * sn
        vabs = np.abs(vx)
        denom = np.maximum(vabs, self.v_floor)
        kappa = (omega * self.re - vx) / denom                        # eq. 7
        alpha_kin = -np.arctan2(vy, vabs)                             # eq. 3
        if self.combined:
            fx, fy, mz = tyres.combined(kappa, alpha, at)
        else:
            fx = tyres.linear_fx(kappa, at, self.c_sigma)             # eq. 6
            fy, mz = tyres.fy0_mz0(alpha, at)
        alpha_dot = denom * self.inv_sigma * (alpha_kin - alpha)      # eq. 3
        # wheel spin (eq. 5): brake and rolling resistance oppose the spin direction
        t_net = drive - fx * self.re
        t_res = brake + self.f_rr * fz
        omega_dot = self.inv_Iw * np.where(
            spin_dir > 0, t_net - t_res,
            np.where(spin_dir < 0, t_net + t_res,
                     np.where(t_res < np.abs(t_net), t_net - np.copysign(t_res, t_net), 0.0)))
        # generalized forces (eq. 2)
        fxb = fx * cs - fy * sn
        fyb = fx * sn + fy * cs
        q_u = fxb.sum() - self.drag * u * abs(u)
        q_v = fyb.sum()
        q_r = (self.x_pos * fyb - self.y_pos * fxb + mz).sum()
        q_phi = -self.roll_damp * p
        m, k, Ixz = self.m, self.k, self.Ixz
        # eq. 1, u_dot and v_dot eliminated, 2x2 system in r_dot, phi_ddot
        ru = q_u + m * r * v - 2.0 * k * r * p
        rv = q_v - m * r * u - k * r * r * phi
        rr = q_r + k * phi * r * v
        rp = q_phi + k * r * u + self.roll_r2 * r * r * phi - self.roll_spring * phi
        kphi = k * phi
        a11 = self.Iz - kphi * kphi / m
        b1 = rr - kphi * ru / m
        b2 = rp + k * rv / m
        det = a11 * self.a22 - Ixz * Ixz
        r_dot = (b1 * self.a22 + Ixz * b2) / det
        phi_ddot = (a11 * b2 + Ixz * b1) / det
        u_dot = (ru - kphi * r_dot) / m
        v_dot = (rv + k * phi_ddot) / m
        psi = x[2]
        c, s = np.cos(psi), np.sin(psi)
        return np.concatenate(([u * c - v * s, u * s + v * c, r, u_dot, v_dot, r_dot, p,
                                phi_ddot], omega_dot, alpha_dot))

    def step(self, x, dt, delta, drive, brake, ax_held, ay_held):
        """One RK4 step (VehicleModel.step: loads and steer angles held over the step,
        friction moments against the spin direction at its start, a wheel whose spin changes
        sign ends locked)."""
        drive = np.asarray(drive, dtype=float)
        brake = np.asarray(brake, dtype=float)
        d = np.sign(x[8:12])
        f = self.derivatives
        held = self.held(x, delta, ax_held, ay_held)
        k1 = f(x, drive, brake, held, d)
        k2 = f(x + 0.5 * dt * k1, drive, brake, held, d)
        k3 = f(x + 0.5 * dt * k2, drive, brake, held, d)
        k4 = f(x + dt * k3, drive, brake, held, d)
        new = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        old_w, new_w = x[8:12], new[8:12]
        locked = (((old_w > 0.0) & (new_w < 0.0)) | ((old_w < 0.0) & (new_w > 0.0))
                  | ((old_w == 0.0) & (k1[8:12] == 0.0)))
        new[8:12] = np.where(locked, 0.0, new_w)
        new[2] = math.remainder(new[2], 2.0 * math.pi)
        return new


# ---- scenario, agreement, timing ------------------------------------------------------------

def make_sim(model: str = 'combined', numpy: bool = False,
             vehicle_overrides: dict | None = None) -> PlantSim:
    """The scenario of bench/plant_step.py (sedan, 80 km/h held, 80 deg step steer at 0 s,
    brake torques 300/0/150/0 N m); with ``numpy`` the model is the NumpyModel."""
    sim = PlantSim(load_preset('sedan', **(vehicle_overrides or {})),
                   SimConfig(longitudinal_model=model),
                   SteerInput(maneuver='step', amplitude=math.radians(80.0), start_time=0.0),
                   {'mode': 'hold', 'target_kmh': 80.0})
    sim.set_brake((300.0, 0.0, 150.0, 0.0))
    if numpy:
        sim.model = sim.stepper = NumpyModel(sim.model)
        sim.state = np.array(sim.state)
    return sim


def trajectory_error(model: str = 'combined', seconds: float = 1.0,
                     vehicle_overrides: dict | None = None) -> float:
    """Largest difference between the numpy and the pure-Python trajectory over the run,
    per state relative to that state's largest magnitude in the run (max over states)."""
    py = make_sim(model, False, vehicle_overrides)
    nu = make_sim(model, True, vehicle_overrides)
    n = int(round(seconds / py.config.dt))
    a = np.empty((n, len(py.state)))
    b = np.empty_like(a)
    for i in range(n):
        py.advance(1)
        nu.advance(1)
        a[i] = py.state
        b[i] = nu.state
    scale = np.abs(a).max(axis=0)
    scale[scale == 0.0] = 1.0
    return float((np.abs(b - a).max(axis=0) / scale).max())


def _time_advance(sim: PlantSim, steps: int) -> float:
    t0 = time.perf_counter()
    sim.advance(steps)
    return (time.perf_counter() - t0) / steps


def compare(model: str = 'combined', steps: int = 2000, repeats: int = 5,
            check: bool = True) -> dict[str, float]:
    """us/step of the numpy and the pure-Python model, best of ``repeats`` interleaved runs of
    ``steps`` steps each, and their ratio numpy/Python. With ``check`` it first asserts that
    the two agree to 1e-9 over 1 s of the scenario."""
    if check:
        err = trajectory_error(model, 1.0)
        assert err <= TOLERANCE, f'numpy model differs from the Python model: {err:.3g}'
    best_np = best_py = math.inf
    for _ in range(repeats):
        best_py = min(best_py, _time_advance(make_sim(model, False), steps))
        best_np = min(best_np, _time_advance(make_sim(model, True), steps))
    return {'numpy_us': best_np * 1e6, 'python_us': best_py * 1e6, 'ratio': best_np / best_py}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--model', choices=('combined', 'linear'), default='combined')
    ap.add_argument('--steps', type=int, default=2000)
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()
    err = trajectory_error(args.model, 1.0)
    print(f'numpy vs pure Python, 1 s of the scenario ({args.model}): largest relative '
          f'difference {err:.2e} (must be <= {TOLERANCE:g})')
    assert err <= TOLERANCE, err
    res = compare(args.model, args.steps, args.repeats, check=False)
    print(f'plant RK4 step ({args.model}): numpy {res["numpy_us"]:6.1f} us/step, pure Python '
          f'{res["python_us"]:6.1f} us/step, ratio numpy/Python {res["ratio"]:.2f}')
    print(json.dumps({'plant_step_numpy': res}))


if __name__ == '__main__':
    main()
