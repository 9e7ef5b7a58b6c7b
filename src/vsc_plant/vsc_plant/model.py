r"""The 8-DOF evaluation plant of Tamaddoni & Taheri (2008): equations of motion and RK4.

Degrees of freedom: longitudinal, lateral, yaw and roll motion of the body and the spin of the
four wheels (paper, "Vehicle plane dynamics"), plus one first-order transient slip angle per
tyre (paper eq. 3) and the planar pose for the trajectory.

State vector (one list of floats, indices below; SI units, REP-103 body axes)::

    0  X      position of the CoM in odom, x        [m]
    1  Y      position of the CoM in odom, y        [m]
    2  psi    heading (yaw angle)                   [rad]
    3  u      longitudinal velocity, body x         [m/s]
    4  v      lateral velocity, body y              [m/s]
    5  r      yaw rate, body z (left positive)      [rad/s]
    6  phi    roll angle of the sprung mass         [rad]  (right-hand about x: leans right > 0)
    7  p      roll rate phi_dot                     [rad/s]
    8-11      wheel spin rates omega FL FR RL RR    [rad/s]
    12-15     transient slip angles alpha FL..RR    [rad]  (alpha > 0 makes Fy > 0)

Inputs (held over one step): road-wheel steer angle delta of the front wheels, four drive
torques, four brake torques (magnitudes >= 0), and the body accelerations used for load
transfer (see "Normal loads"). The algebraic quantities, the normal loads and the steer angles
of the four wheels, are evaluated at the start of each step and held over it too
(:meth:`VehicleModel.held`; "Held over the step" below).

Derivation (Lagrange's equations in body axes, paper eq. 1, after Pacejka, "Tire and Vehicle
Dynamics", 2nd ed., 2005, sect. 1.3)
---------------------------------------------------------------------------------------------
The non-rolling part (mass m - m', the unsprung masses) moves with the reference point O (the
CoM of the vehicle at rest) at velocity (u, v) and yaw rate r. The sprung mass m' rolls by phi
about a roll axis through O's vertical; its CoM is a height h above that axis. For small phi
its CoM is at (0, -h phi, h) from the axis and moves at

    v' = (u + h r phi,  v - h phi_dot)           (body axes, to first order in phi).

Its angular velocity with a roll axis inclined by theta_r (rising to the rear) is
(phi_dot, r phi, r - theta_r phi_dot) in sprung-body axes, so the kinetic energy is

    T = 1/2 (m - m')(u^2 + v^2) + 1/2 m' |v'|^2 + 1/2 I_z r^2
        + 1/2 I_x* phi_dot^2 - I_xz* phi_dot r + 1/2 (I_y' - I_z') r^2 phi^2

with I_x* = I_x' + theta_r^2 I_z' + 2 theta_r I_xz' and I_xz* = I_xz' + theta_r I_z' (I_xz' is
the integral of x z dm over the sprung mass). The potential energy is
V = 1/2 C_phi phi^2 + m' g h cos(phi). Lagrange's equations for the quasi-velocities u, v, r
of a moving frame (Pacejka eq. 1.31),

    d/dt dT/du - r dT/dv = Q_u,   d/dt dT/dv + r dT/du = Q_v,
    d/dt dT/dr - v dT/du + u dT/dv = Q_r,   d/dt dT/dphi_dot - dT/dphi + dV/dphi = Q_phi,

give, keeping terms of first order in phi (paper eq. 1, with its roll angle of opposite sign):

    m (u_dot - r v) + m' h (phi r_dot + 2 r phi_dot)                        = Q_u
    m (v_dot + r u) - m' h phi_ddot + m' h r^2 phi                          = Q_v
    I_z r_dot - I_xz* phi_ddot + m' h phi (u_dot - r v)                     = Q_r
    (I_x* + m' h^2) phi_ddot - m' h (v_dot + r u) - I_xz* r_dot
        - (m' h^2 + I_y' - I_z') r^2 phi + (C_phi - m' g h) phi             = Q_phi

The four accelerations are coupled through a symmetric positive-definite mass matrix;
:meth:`VehicleModel.derivatives` eliminates u_dot and v_dot and solves the remaining 2x2
system in closed form. The steady roll angle follows as phi = m' h a_y / (C_phi - m' g h).

Generalized forces (paper eq. 2), with delta_i the steer angle of wheel i (delta + Dd_i at the
front, Dd_i at the rear) and (x_i, y_i) its position:

    Q_u   = sum_i (Fx_i cos delta_i - Fy_i sin delta_i) - drag
    Q_v   = sum_i (Fx_i sin delta_i + Fy_i cos delta_i)
    Q_r   = sum_i [x_i (Fx_i sin delta_i + Fy_i cos delta_i) - y_i (Fx_i cos delta_i - Fy_i sin delta_i)]
            + sum_i Mz_i
    Q_phi = -K_phi phi_dot

The y_i terms are the track-width moments (t/2)(Fx_right - Fx_left) per axle that the
extracted paper text lacks; without them differential braking could not yaw the car. The tyre
forces act at the ground, whose points do not move when the body rolls, so they enter Q_phi
only through the inertial coupling (the -m' h (v_dot + r u) term).

Tyres (paper eqs. 3-7): lateral force and aligning moment from Magic Formula '94 at the
transient slip angle alpha_i, which lags the kinematic slip angle with relaxation length
sigma_alpha (eq. 3):

    (sigma_alpha / |v_x,i|) alpha_i_dot + alpha_i = alpha_kin,i = delta_i - atan(v_y,i / |v_x,i|)

where (v_x,i, v_y,i) = (u - r y_i, v + r x_i) is the wheel-centre velocity resolved in wheel
axes (the paper's delta - (v + a r)/u for small angles, with each wheel's own lateral
position). Longitudinal slip (eq. 7) kappa_i = (omega_i r_e - v_x,i) / |v_x,i| (negative when
braking). Fx is linear in slip (eq. 6, Fx = C_sigma kappa) saturated at the Magic Formula
peak, or, selectable, Magic Formula '94 with combined slip (see :mod:`vsc_plant.tyre`). The
speed |v_x,i| is floored at ``min_slip_speed`` wherever it appears (slip, kinematic slip angle,
relaxation rate), so that standstill and locked wheels never divide by zero, and so that near
standstill a lateral velocity gives a slip angle of -v_y,i / v_floor and a force that damps
it. (Up to December 2026 the slip angle took the true |v_x,i|: any lateral velocity at
standstill gave a slip angle of 90 degrees: the lateral force switched like a relay and the car
never came to rest; a review found it.)

Roll steer and compliance steer (eq. 4): Dd_i = c_i Fy_i + eps_i phi. The paper writes
c_i C_alpha,i alpha_i, the linear-tyre value of Fy_i; the Magic Formula force (pure slip, at the
transient slip angle, a state) is used here so that compliance steer follows the force that
really deflects the suspension, and saturates with it.

Wheel spin (eq. 5): I_p omega_dot_i = M_drive,i - M_brake,i - Fx_i r_e, with the brake (and
rolling resistance f_r Fz r_e) a friction moment: it opposes rotation and can stop a wheel but
never spin it backwards. A wheel at exactly zero speed stays locked while the brake can hold
the other moments; a step in which the brake would reverse a wheel ends with the wheel locked
at zero (:meth:`VehicleModel.step`).

Normal loads (not printed in the paper): static loads plus longitudinal transfer
m h_cg a_x / L and, per axle, lateral transfer (K_phi,axle phi + C_phi,axle phi_dot +
m' (l/L) h_rc a_y + m_u h_u a_y) / t. The roll parts (stiffness and damping) use the roll angle
and rate at the start of the step; the acceleration parts use the body accelerations of the
previous step (a lag of one step, 1 ms by default, far below the pitch and heave time constants
of about 0.1 s that an 8-DOF model leaves out; it avoids an algebraic loop between loads and
forces).

Held over the step. The inputs, the normal loads and the steer angles (road wheel, roll and
compliance steer) are taken at the start of each step and held over its four RK4 stages, which
integrate the states. Loads and steer angles are algebraic functions of the states, not states:
held, they change from step to step instead of from stage to stage, and each wheel's tyre
factors that depend only on its load are computed once per step (``Tyre.at_load``). The
holds, with the acceleration lag above, make the step first order overall: at 1 ms the yaw rate
of the paper's step is within 0.21 % of its peak of a 1/16 ms run, that of an FMVSS 126 sine
with dwell within 0.45 %, and halving dt halves the error (README "Accuracy of the step",
``bench/step_accuracy.py``; test_model.py). Holding the loads and steer angles as well as the
accelerations (up to 8d3a8ca they were evaluated in every stage) left the paper step's error
as it was and raised the sine with dwell's from 0.38 to 0.45 %, for a quarter fewer
instructions in the every-feature step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from vsc_plant.tyre import Tyre, load_tyre_set
from vsc_plant.vehicle import G, VehicleParams

# State indices.
X, Y, PSI, U, V, R, PHI, P = range(8)
OMEGA = (8, 9, 10, 11)
ALPHA = (12, 13, 14, 15)
N_STATES = 16
STATE_NAMES = ('x', 'y', 'psi', 'u', 'v', 'r', 'phi', 'phi_dot',
               'omega_fl', 'omega_fr', 'omega_rl', 'omega_rr',
               'alpha_fl', 'alpha_fr', 'alpha_rl', 'alpha_rr')

LONGITUDINAL_MODELS = ('linear', 'combined')
AIR_DENSITY = 1.204  # kg/m^3, dry air at 20 deg C and 1013 hPa (ISO 2533 standard atmosphere at 20 C)


TYRE_MODELS = ('mf94', 'linear')

# math functions as module globals: the hot path looks them up once per call, not math.cos
_cos = math.cos
_sin = math.sin
_atan2 = math.atan2
_copysign = math.copysign
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ModelOptions:
    """Model choices that are not properties of the car."""

    mu: float = 1.0                       # road friction scale on the tyres' peak forces
    longitudinal_model: str = 'linear'    # 'linear' (paper eq. 6, saturated) or 'combined'
    tyre_set: str = 'tno_205_60R15'
    min_slip_speed: float = 3.0           # m/s, floor of the slip denominators
    tyre_model: str = 'mf94'              # 'linear': the design model's tyres (see LinearTyre)


def _the_load(fz: float) -> float:
    """The "tyre at load" of a tyre with only the readable interface: the load itself."""
    return fz


#: The readable tyre methods that the at-load functions stand for (vsc_plant.tyre).
_READABLE_CURVES = ('fy0', 'mz0', 'fy0_mz0', 'fx0', 'linear_fx', 'combined',
                    '_lateral', '_aligning', '_longitudinal')


def _at_load_is_its_own(tyre: object) -> bool:
    """Whether the tyre's ``at_load`` and ``*_at`` functions compute its own curves: it has
    them, and its class overrides none of the readable curves below the class that defines
    ``at_load``. A subclass of Tyre that changes ``fy0`` or ``combined`` (and not ``at_load``)
    would otherwise be bypassed by the written-out functions of the class it extends."""
    mro = type(tyre).__mro__
    base = next((c for c in mro if 'at_load' in c.__dict__), None)
    if base is None:
        return False
    for name in _READABLE_CURVES:
        owner = next((c for c in mro if name in c.__dict__), None)
        if owner is not None and owner is not base and issubclass(owner, base):
            return False
    return True


class LinearTyre:
    """Linear tyre of the 2-DOF design model: Fy = C_alpha alpha, Fx = C_sigma kappa, Mz = 0.

    The stiffness is fixed (no load sensitivity, no saturation, no friction limit), so the
    8-DOF plant with these tyres and without roll/compliance steer reproduces the linear
    single-track formulas in steady state. For checks and for comparisons with the design
    model, not for limit handling.
    """

    def __init__(self, cornering_stiffness: float) -> None:
        self.c_alpha = cornering_stiffness

    def fy0(self, alpha: float, fz: float) -> float:
        return self.c_alpha * alpha

    def mz0(self, alpha: float, fz: float) -> float:
        return 0.0

    def fy0_mz0(self, alpha: float, fz: float) -> tuple[float, float]:
        return self.c_alpha * alpha, 0.0

    def linear_fx(self, kappa: float, fz: float, slip_stiffness: float) -> float:
        return slip_stiffness * kappa

    def combined(self, kappa: float, alpha: float, fz: float) -> tuple[float, float, float]:
        raise ValueError("the linear tyre has no combined-slip model: use longitudinal_model 'linear'")

    # The at-load interface of Tyre (see VehicleModel.held): nothing here depends on the load,
    # so the tyre at a load is the load itself.
    at_load = staticmethod(_the_load)
    fy0_at = fy0
    fy0_mz0_at = fy0_mz0
    linear_fx_at = linear_fx
    combined_at = combined


@dataclass
class Outputs:
    """Everything about one state that the node publishes and the tests check."""

    ax: float                # body longitudinal acceleration u_dot - r v [m/s^2]
    ay: float                # body lateral acceleration v_dot + r u [m/s^2]
    r_dot: float
    phi_ddot: float
    fz: tuple[float, float, float, float]
    fx: tuple[float, float, float, float]     # tyre longitudinal forces, wheel axes [N]
    fy: tuple[float, float, float, float]     # tyre lateral forces, wheel axes [N]
    mz: tuple[float, float, float, float]
    kappa: tuple[float, float, float, float]
    alpha_kin: tuple[float, float, float, float]
    steer: tuple[float, float, float, float]  # total steer angle of each wheel [rad]
    brake: tuple[float, float, float, float]  # brake torque applied [N m]


class VehicleModel:
    """The 8-DOF vehicle with four Magic Formula '94 transient tyres (see module docstring).

    Construction precomputes every constant; :meth:`held`, :meth:`derivatives` and
    :meth:`step` work on plain lists of floats. They are the hot path (performance target: one
    RK4 step <= 40 us): constants are read into locals once per call, what a step holds (loads,
    the tyres at those loads, steer angles and their cosines) is computed once per step
    (:meth:`held`), the tyres are called through their at-load functions (``Tyre.at_load``,
    ``fy0_at``, ``fy0_mz0_at``, ``linear_fx_at``, ``combined_at``), and every operation is kept
    in the order of the readable formulation, so that ``test/plant/test_fast_path.py`` can hold
    the results bit-identical to it.
    """

    def __init__(self, vehicle: VehicleParams, options: ModelOptions = ModelOptions()) -> None:
        if options.longitudinal_model not in LONGITUDINAL_MODELS:
            raise ValueError(f'longitudinal_model must be one of {LONGITUDINAL_MODELS}')
        self.vehicle = vehicle
        self.options = options
        p = vehicle
        if options.tyre_model not in TYRE_MODELS:
            raise ValueError(f'tyre_model must be one of {TYRE_MODELS}')
        coeffs = load_tyre_set(options.tyre_set)
        front = Tyre(coeffs, cornering_scale=p.cornering_scale_front, mu=options.mu)
        rear = Tyre(coeffs, cornering_scale=p.cornering_scale_rear, mu=options.mu)
        fz_f, _, fz_r, _ = p.static_loads
        self.mf_tyres = (front, front, rear, rear)
        if options.tyre_model == 'linear':
            lf = LinearTyre(front.cornering_stiffness(fz_f))
            lr = LinearTyre(rear.cornering_stiffness(fz_r))
            self.tyres: tuple = (lf, lf, lr, lr)
        else:
            self.tyres = self.mf_tyres
        self.combined = options.longitudinal_model == 'combined'

        L = p.wheelbase
        self.x_pos = (p.a, p.a, -p.b, -p.b)
        self.y_pos = (0.5 * p.track_front, -0.5 * p.track_front,
                      0.5 * p.track_rear, -0.5 * p.track_rear)
        self.c_sigma = (p.slip_stiffness_front,) * 2 + (p.slip_stiffness_rear,) * 2
        self.sigma = (p.relaxation_length_front,) * 2 + (p.relaxation_length_rear,) * 2
        self.roll_steer = (p.roll_steer_front,) * 2 + (p.roll_steer_rear,) * 2
        self.compliance = (p.compliance_steer_front,) * 2 + (p.compliance_steer_rear,) * 2
        self.fz_static = p.static_loads

        m, ms = p.mass, p.sprung_mass
        h = p.roll_arm
        th = p.roll_axis_inclination
        self.m = m
        self.k = ms * h                                   # m' h
        self.Iz = p.yaw_inertia
        self.Ixz = p.roll_yaw_product + th * p.sprung_yaw_inertia            # I_xz*
        ix_star = (p.sprung_roll_inertia + th * th * p.sprung_yaw_inertia
                   + 2.0 * th * p.roll_yaw_product)                          # I_x*
        self.Ixr = ix_star + ms * h * h                   # roll inertia about the roll axis
        self.a22 = self.Ixr - self.k * self.k / m         # 2x2 block after eliminating v_dot
        self.roll_r2 = ms * h * h + p.sprung_pitch_inertia - p.sprung_yaw_inertia
        self.roll_spring = p.roll_stiffness - ms * G * h  # C_phi - m' g h
        self.roll_damp = p.roll_damping
        self.drag = 0.5 * AIR_DENSITY * p.drag_area
        self.f_rr = p.rolling_resistance * p.rolling_radius
        self.re = p.rolling_radius
        self.inv_Iw = 1.0 / p.wheel_inertia

        # Load transfer coefficients (see module docstring).
        self.lt_long = m * p.cg_height / (2.0 * L)
        self.lt_kf = p.roll_stiffness_front / p.track_front
        self.lt_cf = p.roll_damping_front / p.track_front
        self.lt_kr = p.roll_stiffness_rear / p.track_rear
        self.lt_cr = p.roll_damping_rear / p.track_rear
        self.lt_ayf = (ms * p.b / L * p.roll_centre_height_front
                       + p.unsprung_mass_front * p.unsprung_cg_height) / p.track_front
        self.lt_ayr = (ms * p.a / L * p.roll_centre_height_rear
                       + p.unsprung_mass_rear * p.unsprung_cg_height) / p.track_rear
        # the same constants for normal_loads(), unpacked once per call
        f0, _, r0, _ = self.fz_static
        self._loads = (f0, r0, self.lt_long, self.lt_kf, self.lt_cf, self.lt_ayf,
                       self.lt_kr, self.lt_cr, self.lt_ayr)
        self.v_floor = options.min_slip_speed
        self._build_wheels()

    def _build_wheels(self) -> None:
        # Per-wheel constants in wheel order, unpacked once per wheel: for held() the state
        # index of the slip angle, the tyre's at_load and pure-slip Fy, and the steer gains;
        # for _rates() the state indices, the tyre's calls, geometry and relaxation. A tyre
        # without at_load of its own (the readable interface only, or a subclass that changes
        # a readable curve) is called with the load itself in place of the tyre at load.
        held, wheels = [], []
        for i in range(4):
            tyre = self.tyres[i]
            if _at_load_is_its_own(tyre):
                calls = (tyre.at_load, tyre.fy0_at, tyre.fy0_mz0_at, tyre.linear_fx_at,
                         tyre.combined_at)
            else:
                calls = (_the_load, tyre.fy0, getattr(tyre, 'fy0_mz0', None),
                         getattr(tyre, 'linear_fx', None), getattr(tyre, 'combined', None))
            at_load, fy0_at, fy0_mz0_at, linear_fx_at, combined_at = calls
            held.append((i, ALPHA[i], at_load, fy0_at, self.roll_steer[i], self.compliance[i],
                         i < 2))
            wheels.append((i, OMEGA[i], ALPHA[i], fy0_mz0_at, linear_fx_at, combined_at,
                           self.x_pos[i], self.y_pos[i], self.c_sigma[i], 1.0 / self.sigma[i]))
        self._held_wheels = tuple(held)
        self._wheels = tuple(wheels)
        self._held_key: tuple | None = None      # the last held(): its arguments and result
        self._held_value: list[tuple] = []

    def wheel_spin_rate(self) -> float:
        """The fastest mode of the wheels' slip [1/s] at the static loads, straight running.

        At wheel-centre speeds up to the slip floor the slip is (omega r_e - u) / v_floor
        (eq. 7), Fx_i = C_i times it, and eqs. 5 and 1 give for the slip speeds
        s_i = omega_i r_e - u

            s_i_dot = -(C_i / v_floor) (r_e^2 / I_w) s_i - (1 / m) sum_j (C_j / v_floor) s_j,

        the tyre pulling each wheel back to free rolling and the body along with them; the
        rate is the largest eigenvalue of that matrix (the four wheels in phase: about
        C r_e^2 / (I_w v_floor) plus 3 % for the sedan). C is the slip stiffness dFx/dkappa
        (``slip_stiffness_*`` for the linear Fx, the Magic Formula's BCD_x at the static load
        for combined slip). Above the floor the rates are smaller by v_floor / |v_x|. Explicit
        integrators have a limit on rate x dt (:class:`PlantSim`).

        The matrix is diag(d) + 1 w^T (d_i = C_i r_e^2 / (I_w v_floor), w_i = C_i / (m v_floor)),
        so its largest eigenvalue is the root of 1 + sum_i w_i / (d_i - rate) = 0 above max(d),
        found here by bisection: no LAPACK call, whose BLAS threads would be started in every
        plant process for this one number.
        """
        if self.combined and self.options.tyre_model == 'mf94':
            stiffness = [t.slip_stiffness(fz) for t, fz in zip(self.mf_tyres, self.fz_static)]
        else:
            stiffness = list(self.c_sigma)
        d = [c * self.re * self.re * self.inv_Iw / self.v_floor for c in stiffness]
        w = [c / (self.m * self.v_floor) for c in stiffness]
        # the secular function rises from -inf just above max(d) to >= 0 at max(d) + sum(w)
        lo, hi = max(d), max(d) + sum(w)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if not lo < mid < hi:
                break
            if 1.0 + sum(wi / (di - mid) for di, wi in zip(d, w)) < 0.0:
                lo = mid
            else:
                hi = mid
        return hi

    def replace_tyres(self, tyres: Sequence, slip_stiffness: Sequence[float] | None = None) -> None:
        """Use other tyre objects (same interface as :class:`LinearTyre`), e.g. for checks of
        the rigid-body equations without tyre forces, or a subclass of
        :class:`~vsc_plant.tyre.Tyre`. A tyre is called through its at-load functions only
        where they compute its own curves; one that overrides a readable curve (``fy0``,
        ``combined``, ...) and not ``at_load`` is called through its readable curves."""
        self.tyres = tuple(tyres)
        if slip_stiffness is not None:
            self.c_sigma = tuple(slip_stiffness)
        self._build_wheels()

    # ---- state helpers ----------------------------------------------------------------
    def initial_state(self, speed: float) -> list[float]:
        """Straight running at ``speed`` with free-rolling wheels and no slip."""
        x = [0.0] * N_STATES
        x[U] = speed
        for i in OMEGA:
            x[i] = speed / self.re
        return x

    def normal_loads(self, phi: float, phi_dot: float, ax: float, ay: float
                     ) -> tuple[float, float, float, float]:
        """Tyre normal loads FL, FR, RL, RR [N], never negative (a lifted wheel carries 0)."""
        f0, r0, lt_long, lt_kf, lt_cf, lt_ayf, lt_kr, lt_cr, lt_ayr = self._loads
        dl = lt_long * ax                                   # longitudinal transfer, per wheel
        df = lt_kf * phi + lt_cf * phi_dot + lt_ayf * ay    # lateral transfer, front axle
        dr = lt_kr * phi + lt_cr * phi_dot + lt_ayr * ay    # lateral transfer, rear axle
        fl = f0 - dl - df
        fr = f0 - dl + df
        rl = r0 + dl - dr
        rr = r0 + dl + dr
        # max(0, .) written as conditionals (the same result, NaN -> 0 included; no calls)
        return (fl if fl > 0.0 else 0.0, fr if fr > 0.0 else 0.0,
                rl if rl > 0.0 else 0.0, rr if rr > 0.0 else 0.0)

    # ---- equations of motion ----------------------------------------------------------
    @staticmethod
    def spin_directions(x: Sequence[float]) -> tuple[int, int, int, int]:
        """Sign of each wheel's spin (+1, -1, or 0 for a wheel at exactly zero)."""
        a, b, c, d = x[8], x[9], x[10], x[11]
        return ((a > 0.0) - (a < 0.0), (b > 0.0) - (b < 0.0),
                (c > 0.0) - (c < 0.0), (d > 0.0) - (d < 0.0))

    def held(self, x: Sequence[float], delta: float, ax_held: float, ay_held: float
             ) -> list[tuple]:
        """What a step from state ``x`` holds, per wheel: (fz, the tyre at fz, steer angle,
        its cosine, its sine).

        The normal loads (from the roll state of ``x`` and the held body accelerations) and
        the steer angles (road-wheel angle ``delta`` at the front, roll and compliance steer,
        eq. 4) are algebraic, not states: they are evaluated at the start of the step and held
        over its four stages, as ``delta`` itself is (see the module docstring).

        The last result is kept with what it depends on (roll angle and rate, the four slip
        angles, ``delta``, the accelerations): the outputs of a published state and the next
        step from it ask for the same, and the second call then costs a comparison. The list
        returned may be that kept one: read it, do not change it.
        """
        phi = x[PHI]
        key = (phi, x[P], x[12], x[13], x[14], x[15], delta, ax_held, ay_held)
        if key == self._held_key:
            return self._held_value
        fz = self.normal_loads(phi, x[P], ax_held, ay_held)
        held = []
        for i, i_alpha, at_load, fy0_at, roll_steer, c_i, front in self._held_wheels:
            fzi = fz[i]
            at = at_load(fzi)
            # roll and compliance steer (eq. 4); the compliance follows the pure-slip lateral
            # force at the transient slip angle, a state, so there is no algebraic loop
            fy0 = fy0_at(x[i_alpha], at) if c_i != 0.0 else 0.0
            steer = c_i * fy0 + roll_steer * phi
            if front:
                steer += delta
            if steer != 0.0:
                held.append((fzi, at, steer, _cos(steer), _sin(steer)))
            else:
                held.append((fzi, at, steer, 1.0, 0.0))
        self._held_key, self._held_value = key, held
        return held

    def derivatives(self, x: Sequence[float], delta: float, drive: Sequence[float],
                    brake: Sequence[float], ax_held: float, ay_held: float,
                    out: Outputs | None = None,
                    spin_dir: Sequence[int] | None = None) -> list[float]:
        """dx/dt at state ``x`` under held inputs, with the loads and steer angles of ``x``
        (as in the first stage of a step from ``x``); fills ``out`` with forces if given.

        ``spin_dir`` fixes the direction in which the brake and rolling-resistance moments act
        (the sign of each wheel's spin at the start of the step, see :meth:`step`); by
        default it is taken from ``x``.
        """
        if spin_dir is None:
            spin_dir = self.spin_directions(x)
        return self._rates(x, drive, brake, self.held(x, delta, ax_held, ay_held), spin_dir,
                           out)

    def _rates(self, x: Sequence[float], drive: Sequence[float], brake: Sequence[float],
               held: Sequence[tuple], spin_dir: Sequence[int], out: Outputs | None = None
               ) -> list[float]:
        """dx/dt at ``x`` with what a step holds (:meth:`held`): one stage of :meth:`step`."""
        u, v, r, phi, p = x[U], x[V], x[R], x[PHI], x[P]
        vfloor = self.v_floor
        re = self.re
        inv_iw = self.inv_Iw
        f_rr = self.f_rr
        combined = self.combined
        sum_fx = sum_fy = sum_mz = 0.0
        dx = [0.0] * N_STATES
        if out is not None:
            per_wheel = []
        for ((i, i_omega, i_alpha, tyre_fy0_mz0, tyre_linear_fx, tyre_combined, xi, yi,
              c_sigma, inv_sigma), (fzi, at, steer, cs, sn)) in zip(self._wheels, held):
            alpha = x[i_alpha]
            # wheel-centre velocity in body axes, then along and across the wheel
            vxb = u - r * yi
            vyb = v + r * xi
            if steer != 0.0:
                vx = vxb * cs + vyb * sn
                vy = vyb * cs - vxb * sn
            else:
                vx, vy = vxb, vyb
            vabs = vx if vx >= 0.0 else -vx
            denom = vabs if vabs > vfloor else vfloor
            kappa = (x[i_omega] * re - vx) / denom                             # eq. 7
            alpha_kin = -_atan2(vy, denom)                                     # eq. 3 (kinematic)
            if combined:
                fx, fy, mz = tyre_combined(kappa, alpha, at)    # Tyre.combined at the load
            else:
                fy, mz = tyre_fy0_mz0(alpha, at)                # Tyre.fy0, mz0 at the load
                fx = tyre_linear_fx(kappa, at, c_sigma)                       # eq. 6
            # transient slip (eq. 3): alpha_dot = |v_x| / sigma (alpha_kin - alpha)
            dx[i_alpha] = denom * inv_sigma * (alpha_kin - alpha)
            # wheel spin (eq. 5); brake and rolling resistance oppose rotation only
            t_net = drive[i] - fx * re
            t_res = brake[i] + f_rr * fzi
            direction = spin_dir[i]
            if direction > 0:
                dx[i_omega] = (t_net - t_res) * inv_iw
            elif direction < 0:
                dx[i_omega] = (t_net + t_res) * inv_iw
            elif t_res < abs(t_net):
                dx[i_omega] = (t_net - _copysign(t_res, t_net)) * inv_iw
            # else: held locked, dx stays 0
            # generalized forces (eq. 2), including the track-width moments
            fxb = fx * cs - fy * sn
            fyb = fx * sn + fy * cs
            sum_fx += fxb
            sum_fy += fyb
            sum_mz += xi * fyb - yi * fxb + mz
            if out is not None:
                per_wheel.append((fx, fy, mz, kappa, alpha_kin, steer, brake[i]))

        q_u = sum_fx - self.drag * u * abs(u)
        q_v = sum_fy
        q_r = sum_mz
        q_phi = -self.roll_damp * p
        m, k, Ixz = self.m, self.k, self.Ixz
        # right-hand sides of eq. 1 after moving velocity terms across
        ru = q_u + m * r * v - 2.0 * k * r * p
        rv = q_v - m * r * u - k * r * r * phi
        rr = q_r + k * phi * r * v
        rp = q_phi + k * r * u + self.roll_r2 * r * r * phi - self.roll_spring * phi
        # eliminate u_dot = (ru - k phi r_dot)/m and v_dot = (rv + k phi_ddot)/m
        kphi = k * phi
        a11 = self.Iz - kphi * kphi / m
        a22 = self.a22
        b1 = rr - kphi * ru / m
        b2 = rp + k * rv / m
        det = a11 * a22 - Ixz * Ixz
        r_dot = (b1 * a22 + Ixz * b2) / det
        phi_ddot = (a11 * b2 + Ixz * b1) / det
        u_dot = (ru - kphi * r_dot) / m
        v_dot = (rv + k * phi_ddot) / m

        psi = x[PSI]
        c, s = _cos(psi), _sin(psi)
        dx[X] = u * c - v * s
        dx[Y] = u * s + v * c
        dx[PSI] = r
        dx[U] = u_dot
        dx[V] = v_dot
        dx[R] = r_dot
        dx[PHI] = p
        dx[P] = phi_ddot
        if out is not None:
            out.ax, out.ay = u_dot - r * v, v_dot + r * u
            out.r_dot, out.phi_ddot = r_dot, phi_ddot
            out.fz = (held[0][0], held[1][0], held[2][0], held[3][0])
            (out.fx, out.fy, out.mz, out.kappa, out.alpha_kin, out.steer,
             out.brake) = zip(*per_wheel)
        return dx

    def step(self, x: list[float], dt: float, delta: float, drive: Sequence[float],
             brake: Sequence[float], ax_held: float, ay_held: float) -> list[float]:
        """One classical RK4 step of length dt with the inputs held; returns the new state.

        The inputs, the normal loads and the steer angles (:meth:`held`) are held over the
        four stages.

        The friction moments (brake, rolling resistance) act against the spin direction at the
        start of the step in all four stages, so the stages do not chatter about zero spin.
        After the step a wheel whose spin changed sign is set to exactly zero (locked): only
        the brake and rolling-resistance moments can slow a wheel that fast, and a friction
        moment cannot reverse it (the stack does not model reversing). A wheel that started
        the step held locked (zero spin, zero spin acceleration) stays at exactly zero.
        """
        f = self._rates
        spin = self.spin_directions(x)
        held = self.held(x, delta, ax_held, ay_held)
        k1 = f(x, drive, brake, held, spin)
        h2 = 0.5 * dt
        x2 = [xi + h2 * ki for xi, ki in zip(x, k1)]
        k2 = f(x2, drive, brake, held, spin)
        x3 = [xi + h2 * ki for xi, ki in zip(x, k2)]
        k3 = f(x3, drive, brake, held, spin)
        x4 = [xi + dt * ki for xi, ki in zip(x, k3)]
        k4 = f(x4, drive, brake, held, spin)
        h6 = dt / 6.0
        new = [xi + h6 * (a + 2.0 * b + 2.0 * c + d)
               for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]
        for i in OMEGA:
            old, now = x[i], new[i]
            # compare signs, not the product: a tiny spin times a small one underflows to 0
            if (old > 0.0 > now) or (old < 0.0 < now) or (old == 0.0 and k1[i] == 0.0):
                new[i] = 0.0
        new[PSI] = math.remainder(new[PSI], _TWO_PI)
        return new

    def outputs(self, x: Sequence[float], delta: float, drive: Sequence[float],
                brake: Sequence[float], ax_held: float, ay_held: float) -> Outputs:
        """Forces, loads, slips and accelerations at state ``x`` (not on the hot path)."""
        out = Outputs(0.0, 0.0, 0.0, 0.0, (), (), (), (), (), (), (), ())
        self.derivatives(x, delta, drive, brake, ax_held, ay_held, out)
        return out
