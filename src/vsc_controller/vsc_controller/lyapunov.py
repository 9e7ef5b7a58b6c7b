"""The Lyapunov-based adaptive stability controller (paper eqs. 10-23), with projection.

No rclpy here. Source: S. H. Tamaddoni, S. Taheri, "A new control algorithm for vehicle
stability control", ASME IDETC/CIE 2008, DETC2008-49304; notation of
:mod:`vsc_controller.design_model` (A, B(p, u), C(p), H of eqs. 9 and 18, p = [Cf, Cr]^T).

Control law (eq. 16), with hats the current estimates and x~ = x - x_d:

    U = A xd_dot + B(p^) x_d - C(p^) delta - D x~,         D = diag(d_v, d_r) > 0.

Implemented through the identity B(p) x_d - C(p) delta = B0 x_d + H(x_d, delta) p
(design_model, eq. 18), i.e. U = A xd_dot + B0 x_d + H p^ - D x~: H is needed for the
adaptation anyway, and H p^ is minus the estimated linear tyre force and moment at the
desired state.

Error dynamics. Substituting eq. 16 into eq. 8: A x~_dot = -(B(p) + D) x~ + H p~ with
p~ = p^ - p (eq. 17-19).

Adaptation (eq. 22), with Gamma the adaptation GAIN:

    p^_dot = -Gamma H^T x~,        Gamma = diag(gamma_f, gamma_r).

The paper writes Gamma^-1 H^T x~ and gives Gamma = diag(10e9, 10e9); with Gamma^-1 = 1e-10
the estimates would not move in a lifetime (NOTES section 3), so the printed number can only
be the gain. The ``paper`` preset reads 10e9 as 1e10 (MATLAB's e-notation) and the printed
D = diag(10e6, 10e6) as 1e6, as NOTES does; read alike they would be (1e9, 1e6) or
(1e10, 1e7), and D = 1e7 makes the 1 kHz loop unstable, with one sample of delay or none
(:func:`vsc_controller.tuning.loop_damping`: spectral radius 2.54 and 5.48). With that convention the Lyapunov function is

    V = 1/2 x~^T A x~ + 1/2 p~^T Gamma^-1 p~                 (eq. 10 without its integral)

and along the error dynamics V_dot = -x~^T (D + B(p)) x~ (exactly: the cross terms x~^T H p~
cancel). The paper adds integral(x~^T B x~ dt) to V (eq. 10) so that V_dot = -x~^T D x~
(eq. 23). Both are implemented in :func:`lyapunov_along` and tested.

The v_d = v trap. The paper takes the desired lateral velocity equal to the measured one, so
x~ = [0, r - r_d]: the first row of the error dynamics is degenerate. Its control force
Uv = m v_dot + m u r_d + (H p^)_1 contains the measured v_dot itself; applied to the plant,
m v_dot + ... = Cf delta + Uv would cancel m v_dot on both sides, leaving no lateral
dynamics: an algebraic loop. Sampled, it becomes a unit-gain integrator of its own past,
Uv_k = Uv_{k-1} + m (error of the measured v_dot) + (terms in p~ and r~): any accelerometer
offset b ramps Uv up by m b every sample (tested). Uv cannot be produced by differential
braking anyway (the allocator realises only the yaw moment Ur). So this stack applies only
Ur; Uv is computed and published as the paper's "force needed" (its Fig. 6) for comparison,
never actuated.
The theory still holds exactly on the yaw row: with Uv not applied,

    I_z r~_dot = -(B22(p) + d_r) r~ + H_2 p~,     H_2 = [-a alpha_f,d, b alpha_r,d],
    V_dot      = -(B22 + d_r) r~^2 = -x~^T (D + B) x~   (x~_1 = 0),

whatever v does (v is driven by the plant, and v_d follows it). Consequences: adaptation is
driven by the yaw error alone, through ONE regressor row H_2. In a steady turn H_2 is
constant, so only the combination H_2 p~ = 0 is learnt (a line in the (Cf, Cr) plane): a
step steer cannot identify both stiffnesses. A persistently exciting steer (several
frequencies, which move alpha_f,d and alpha_r,d out of proportion) can. Both are tested.

How well, and how fast. H_2 p = -(a Fy_f - b Fy_r) at the desired state: the tyre yaw
moment, a small difference of two large moments (it only has to balance I_z r_dot and Ur).
So H_2 is nearly orthogonal to p, and the overall scale of (Cf, Cr) is the weakly excited
direction of the averaged regressor <H_2^T H_2>: for the sedan at 80 km/h, a sum of sines of
0.02 rad at 1 and 3 Hz gives eigenvalues 3.1e-7 and 7.4e-4 m^2 (ratio 4e-4), the weak
eigenvector within a few degrees of p/|p|. Starting from p^(0) = 0, p~(0) = -p lies almost
entirely in that direction. Where the adaptation is slow against the error dynamics
(Gamma lambda_max / I_z << ((B22 + d_r) / I_z)^2) it converges at about
Gamma lambda_min / (B22 + d_r): with the paper's gains (1e10, 1e6) a time constant of about
330 s (simulated: 7 % and 11 % of the way after 30 s). Larger gains do not help in
proportion, because the strong direction then rings: with Gamma = 1e12 and d_r = 1e5 (the
test) the formula says 0.36 s, the simulation takes about 15 s to reach 5 %. After a step, the steady H_2 line passes close to the
origin: from p^(0) = 0 the estimates hardly move; from elsewhere they settle on the line
at roughly the right Cf/Cr ratio and the wrong scale. The sampled law (zero-order hold at
dt) also biases the estimates along the weak direction by an amount proportional to dt
(started at the true values with Gamma = 1e12: 2.6 % at dt = 0.2 ms, 1.3 % at 0.1 ms,
0.6 % at 0.05 ms; at 1 ms that gain is unstable). What the law learns at 1 kHz with a gain
that is stable there is the moment balance, not the stiffnesses.

Integration of the adaptation: the trapezoidal rule over the last sample interval,

    p^_k = p^_{k-1} - Gamma dt_k (g_{k-1} + g_k) / 2,     g = H^T x~,

which is explicit here because g depends only on measurements and the reference, never on
p^ (second order, against first order for explicit Euler). The first sample after a start,
a reset, a low-speed phase or a bad input does not integrate (no g_{k-1}).

Projection (goes beyond the paper, which has none; Ioannou and Sun, "Robust Adaptive
Control", 1996, sec. 8.5.1; Krstic, Kanellakopoulos and Kokotovic, "Nonlinear and Adaptive
Control Design", 1995, app. E): each estimate is kept in [p_min, p_max]. With a diagonal
Gamma the projection onto a box is a per-coordinate clip after each step: an estimate at a
bound stops integrating outward and moves freely inward. If the true p lies in the box, the
clip can only reduce p~^T Gamma^-1 p~, so V_dot <= -x~^T (D + B) x~ still holds; what it
buys is bounded estimates when the model is wrong (tyre saturation, an unreachable
reference, delays), where the paper's law drifts (NOTES section 7).

Low speed: below ``min_speed`` the output is zero and adaptation is frozen.

Presets: ``paper`` (the paper's numbers, no projection, for the ideal loop) and ``tuned``
(for the loop this stack runs: 1 kHz, designed for one sample of transport delay, the worse
case of its loop; how the numbers were chosen: :mod:`vsc_controller.tuning`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from vsc_plant.paramspec import ParameterError, ParamSpec, check_all

from vsc_controller.base import (MIN_SPEED_SPEC, Controller, ControllerInput, ControllerOutput,
                                 register)
from vsc_controller.design_model import DesignModel, matrix_B, regressor
from vsc_controller.reference import ReferenceParams, desired_yaw_rate

_P = ParamSpec
# p^_dot [N/(rad s)] per H^T x~ [m/s], radians counted as 1: H's rows give rad m/s (the v
# row) and m rad^2/s (the yaw row); Gamma^-1 p~^2 is in J
_GAIN_UNIT = 'N/m'
_STIFF = 'N/rad'
#: Specs of the Lyapunov controller's parameters (ROS parameters ``lyapunov.<name>``).
#: Defaults are the ``tuned`` preset.
LYAPUNOV_SPECS: tuple[ParamSpec, ...] = (
    _P('d_v', 1e5, 'error feedback gain D11 on the lateral-velocity error (eq. 16)', 'N s/m',
       0.0, 1e9, lo_open=True),
    _P('d_r', 1e5, 'error feedback gain D22 on the yaw-rate error (eq. 16)', 'N m s/rad',
       0.0, 1e9, lo_open=True),
    _P('gamma_f', 1e8, 'adaptation gain Gamma11 for the front axle stiffness (eq. 22, as a gain)',
       _GAIN_UNIT, 0.0, 1e13),
    _P('gamma_r', 1e8, 'adaptation gain Gamma22 for the rear axle stiffness (eq. 22, as a gain)',
       _GAIN_UNIT, 0.0, 1e13),
    _P('cf0', 0.0, 'initial estimate of the front axle cornering stiffness', _STIFF, -1e7, 1e7),
    _P('cr0', 0.0, 'initial estimate of the rear axle cornering stiffness', _STIFF, -1e7, 1e7),
    _P('projection', True, 'keep the estimates within [min, max] (not in the paper)'),
    _P('cf_min', 0.0, 'lower bound of the front stiffness estimate (projection)',
       _STIFF, -1e7, 1e7),
    _P('cf_max', 2.5e5, 'upper bound of the front stiffness estimate (projection)',
       _STIFF, -1e7, 1e7),
    _P('cr_min', 0.0, 'lower bound of the rear stiffness estimate (projection)',
       _STIFF, -1e7, 1e7),
    _P('cr_max', 2.5e5, 'upper bound of the rear stiffness estimate (projection)',
       _STIFF, -1e7, 1e7),
    _P('cf_ref', 120000.0, 'nominal front axle stiffness against which the reported Lyapunov'
       ' value is evaluated (the paper: 120,000)', _STIFF, 0.0, 1e7),
    _P('cr_ref', 84000.0, 'nominal rear axle stiffness against which the reported Lyapunov'
       ' value is evaluated (the paper: 84,000)', _STIFF, 0.0, 1e7),
    MIN_SPEED_SPEC,
)

#: Named presets. ``paper``: DETC2008-49304 as printed (Gamma read as a gain, p^(0) = 0, no
#: projection). ``tuned``: 1 kHz loop, one sample of delay or none (see vsc_controller.tuning).
LYAPUNOV_PRESETS: dict[str, dict[str, Any]] = {
    'paper': {'d_v': 1e6, 'd_r': 1e6, 'gamma_f': 1e10, 'gamma_r': 1e10,
              'cf0': 0.0, 'cr0': 0.0, 'projection': False},
    'tuned': {},
}


@dataclass(frozen=True, slots=True)
class LyapunovParams:
    """Parameters of :class:`LyapunovController`; meanings and ranges in :data:`LYAPUNOV_SPECS`.

    Build with :meth:`preset` or :meth:`from_mapping` (spec defaults fill missing values);
    direct construction is validated too.
    """

    d_v: float
    d_r: float
    gamma_f: float
    gamma_r: float
    cf0: float
    cr0: float
    projection: bool
    cf_min: float
    cf_max: float
    cr_min: float
    cr_max: float
    cf_ref: float
    cr_ref: float
    min_speed: float

    def __post_init__(self) -> None:
        check_all(LYAPUNOV_SPECS, asdict(self), prefix='lyapunov.')
        for axle in ('cf', 'cr'):
            lo, hi, p0 = (getattr(self, axle + s) for s in ('_min', '_max', '0'))
            if not lo < hi:
                raise ParameterError(f"parameter 'lyapunov.{axle}_min': {lo!r} N/rad must be "
                                     f"below lyapunov.{axle}_max = {hi!r} N/rad")
            if self.projection and not lo <= p0 <= hi:
                raise ParameterError(f"parameter 'lyapunov.{axle}0': {p0!r} N/rad is outside "
                                     f'the projection bounds [{lo:g}, {hi:g}] N/rad')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'LyapunovParams':
        return cls(**check_all(LYAPUNOV_SPECS, values, prefix='lyapunov.'))

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> 'LyapunovParams':
        """A named preset (``paper`` or ``tuned``) with some values overridden (validated)."""
        if name not in LYAPUNOV_PRESETS:
            raise ParameterError(f"parameter 'controller.preset': {name!r} is not one of "
                                 f"{', '.join(LYAPUNOV_PRESETS)}")
        values = preset_values(name)
        values.update(overrides)
        return cls.from_mapping(values)


def preset_values(name: str) -> dict[str, Any]:
    """All parameter values of a preset, by spec name (spec defaults filled in)."""
    values = {s.name: s.default for s in LYAPUNOV_SPECS}
    values.update(LYAPUNOV_PRESETS[name])
    return values


class LyapunovController(Controller):
    """Eq. 16 with adaptation eq. 22 (trapezoidal, projected); applies only Ur (see module doc)."""

    kind = 'lyapunov'

    def __init__(self, model: DesignModel, reference: ReferenceParams,
                 params: LyapunovParams | None = None) -> None:
        self.model = model
        self.reference = reference
        self.params = params if params is not None else LyapunovParams.preset('tuned')
        p = self.params
        self._m, self._iz, self._wheelbase = model.mass, model.yaw_inertia, model.wheelbase
        # 1/gamma for V (a coordinate with zero gain does not adapt: its term is omitted)
        self._inv_gf = 1.0 / p.gamma_f if p.gamma_f > 0.0 else 0.0
        self._inv_gr = 1.0 / p.gamma_r if p.gamma_r > 0.0 else 0.0
        self.cf_hat = p.cf0
        self.cr_hat = p.cr0
        self._g1 = 0.0
        self._g2 = 0.0
        self._have_prev = False

    def reset(self) -> None:
        self.cf_hat = self.params.cf0
        self.cr_hat = self.params.cr0
        self._have_prev = False

    def retune(self, new: Controller) -> None:
        """New gains, bounds and reference; the estimates are kept (``cf0``/``cr0`` act at the
        next :meth:`reset`), projected into the new bounds when projection is on."""
        assert isinstance(new, LyapunovController)
        self.reference, self.params = new.reference, new.params
        self._inv_gf, self._inv_gr = new._inv_gf, new._inv_gr
        p = self.params
        if p.projection:
            self.cf_hat = min(max(self.cf_hat, p.cf_min), p.cf_max)
            self.cr_hat = min(max(self.cr_hat, p.cr_min), p.cr_max)

    def lyapunov_value(self, v_err: float, r_err: float) -> float:
        """V = 1/2 x~^T A x~ + 1/2 p~^T Gamma^-1 p~ with p~ = p^ - [cf_ref, cr_ref] [J]."""
        p = self.params
        ef = self.cf_hat - p.cf_ref
        er = self.cr_hat - p.cr_ref
        return 0.5 * (self._m * v_err * v_err + self._iz * r_err * r_err
                      + self._inv_gf * ef * ef + self._inv_gr * er * er)

    def update(self, inp: ControllerInput, dt: float) -> ControllerOutput:
        p = self.params
        if not inp.is_finite():
            self._have_prev = False
            return ControllerOutput.zero(self.cf_hat, self.cr_hat)
        u = inp.u
        r_d, r_d_dot = desired_yaw_rate(self.reference, self._wheelbase, u, inp.delta,
                                        inp.delta_dot, inp.u_dot, inp.mu)
        v_d = inp.v                               # paper: desired lateral velocity = measured
        v_d_dot = inp.v_dot
        if u < p.min_speed:
            self._have_prev = False               # freeze adaptation, no output
            return ControllerOutput.zero(self.cf_hat, self.cr_hat, v_d, r_d)
        v_err = inp.v - v_d                       # x~ = x - x_d (identically 0 here)
        r_err = inp.r - r_d
        h11, h12, h21, h22 = regressor(self.model, u, v_d, r_d, inp.delta)    # eq. 18
        g1 = h11 * v_err + h21 * r_err            # H^T x~
        g2 = h12 * v_err + h22 * r_err
        if self._have_prev and dt > 0.0:
            half = 0.5 * dt
            cf = self.cf_hat - p.gamma_f * half * (self._g1 + g1)   # eq. 22, trapezoidal
            cr = self.cr_hat - p.gamma_r * half * (self._g2 + g2)   # eq. 22, trapezoidal
            if p.projection:                      # box projection (beyond the paper)
                cf = p.cf_min if cf < p.cf_min else p.cf_max if cf > p.cf_max else cf
                cr = p.cr_min if cr < p.cr_min else p.cr_max if cr > p.cr_max else cr
            self.cf_hat, self.cr_hat = cf, cr
        self._g1, self._g2 = g1, g2
        self._have_prev = True
        cf, cr = self.cf_hat, self.cr_hat
        # eq. 16: U = A xd_dot + B0 x_d + H p^ - D x~ (= A xd_dot + B(p^) x_d - C(p^) delta - D x~)
        uv = self._m * (v_d_dot + u * r_d) + h11 * cf + h12 * cr - p.d_v * v_err
        ur = self._iz * r_d_dot + h21 * cf + h22 * cr - p.d_r * r_err
        return ControllerOutput(uv, ur, v_d, r_d, cf, cr, self.lyapunov_value(v_err, r_err), True)


def make_lyapunov(model: DesignModel, reference: ReferenceParams, preset: str = 'tuned',
                  **params: Any) -> LyapunovController:
    """Registry factory: the ``preset``'s parameters with ``params`` overriding them."""
    return LyapunovController(model, reference, LyapunovParams.preset(preset, **params))


register('lyapunov', make_lyapunov)


# ---- analysis helpers (offline, numpy) ------------------------------------------------------

def lyapunov_function(x_err: Sequence[float], p_err: Sequence[float],
                      A: Sequence[Sequence[float]], Gamma: Sequence[Sequence[float]]) -> float:
    """V = 1/2 x~^T A x~ + 1/2 p~^T Gamma^-1 p~ (eq. 10 without its integral; Gamma a GAIN).

    ``A`` and ``Gamma`` are 2x2 (symmetric positive definite) matrices; x~ = x - x_d,
    p~ = p^ - p.
    """
    x = np.asarray(x_err, dtype=float)
    q = np.asarray(p_err, dtype=float)
    return float(0.5 * x @ np.asarray(A, float) @ x
                 + 0.5 * q @ np.linalg.solve(np.asarray(Gamma, float), q))


class LyapunovTrace(NamedTuple):
    """V along a run, its numerical time derivative, and the theory's V_dot (arrays)."""

    V: np.ndarray
    V_dot: np.ndarray
    V_dot_theory: np.ndarray


def lyapunov_along(t: np.ndarray, v_err: np.ndarray, r_err: np.ndarray, cf_hat: np.ndarray,
                   cr_hat: np.ndarray, cf: float, cr: float, u: np.ndarray | float,
                   model: DesignModel, d_v: float, d_r: float, gamma_f: float, gamma_r: float,
                   integral_term: bool = False) -> LyapunovTrace:
    """Evaluate V and V_dot along a recorded run (true stiffnesses cf, cr known, e.g. a sim).

    Without ``integral_term``: V = 1/2 x~^T A x~ + 1/2 p~^T Gamma^-1 p~ and the theory says
    V_dot = -x~^T (D + B(p, u)) x~. With it, V also contains integral(x~^T B x~ dt) (eq. 10,
    trapezoidal quadrature) and the theory is V_dot = -x~^T D x~ (eq. 23). ``V_dot`` is the
    numerical derivative of V (``numpy.gradient``, second order), to be compared with
    ``V_dot_theory``. Gains must be positive.
    """
    t = np.asarray(t, float)
    ev = np.asarray(v_err, float)
    er = np.asarray(r_err, float)
    pf = np.asarray(cf_hat, float) - cf
    pr = np.asarray(cr_hat, float) - cr
    V = 0.5 * (model.mass * ev ** 2 + model.yaw_inertia * er ** 2
               + pf ** 2 / gamma_f + pr ** 2 / gamma_r)
    uu = np.broadcast_to(np.asarray(u, float), t.shape)
    (b11, b12), (b21, b22) = matrix_B(model, cf, cr, uu)   # eq. 9 (works elementwise)
    xbx = b11 * ev ** 2 + (b12 + b21) * ev * er + b22 * er ** 2
    xdx = d_v * ev ** 2 + d_r * er ** 2
    if integral_term:
        V = V + np.concatenate(([0.0], np.cumsum(0.5 * (xbx[1:] + xbx[:-1]) * np.diff(t))))
        theory = -xdx                                         # eq. 23
    else:
        theory = -(xdx + xbx)
    return LyapunovTrace(V, np.gradient(V, t), theory)

