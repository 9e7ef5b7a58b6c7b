"""Optional compiled (numba) RK4 step of the 8-DOF plant: :class:`CompiledModel`.

What it is: :meth:`vsc_plant.model.VehicleModel.step` (classical RK4, spin directions fixed
at the start of the step, wheel-lock clamp, psi wrapped with ``math.remainder``) written as one
``@numba.njit`` kernel, with what a step holds (``VehicleModel.held``: the normal loads and
steer angles), the derivative evaluation and the tyre curves (``Tyre.fy0``/``fy0_mz0``,
``linear_fx``, ``combined``, :class:`LinearTyre`) as njit helpers inlined into it. Selected
with the plant's ``backend: numba``; nothing else in ``vsc_plant`` imports this module, so the
rest works without numba.

The reference is the Python :class:`VehicleModel`: every operation here is the one of its
step, in the same order, without fastmath, so the results are bit-identical. The kernel's
curves follow the readable ``Tyre`` methods, computing a load's factors in every call, where
the Python step takes them once per wheel and step (``Tyre.at_load``): the same operations on
the same held load, so the same numbers. ``test/plant/test_compiled.py`` holds them so, and
``test/plant/test_compiled.py`` holds them so (``==`` on every state element after every step
of several-thousand-step trajectories, NaN matched by ``math.isnan``). Mind that when editing
either side. Where numba's math differs from CPython's, the kernel carries a port of CPython
3.11's C code (``Modules/mathmodule.c``):

- ``math.hypot``: CPython's own vector_norm (scaling, Veltkamp-Dekker split, compensated sum,
  differential correction), not libm ``hypot``, which differs from it in the last bit for a
  small fraction of inputs (the tests count them). Python 3.12 changed its branch for
  subnormal values; the port follows the running interpreter there (``_SUBNORMAL_RESCALE``),
  and the tests compare it with the running interpreter's ``math.hypot``. Its main branch
  (3.11's Veltkamp-Dekker split; 3.12 uses fma) gave the same bits as 3.12.1's in every
  normal pair tried (the test's sample and 10^6 more), which is evidence, not proof.
- ``math.remainder``: CPython's m_remainder (fmod and the half-way rule; exact).
- ``math.atan2``: CPython's special cases for infinities, zeros and NaN before libm atan2.
- errors: like CPython, ``sin``/``cos``/``tan`` of an infinity and ``remainder`` of one raise
  ValueError, ``exp`` overflow raises OverflowError, a float division by zero
  ZeroDivisionError.

sin, cos, tan, atan, atan2 and exp are glibc's in both (numba calls libm), which is what makes
the equality possible on this platform; the tests are what establish it.

Constants: :class:`CompiledModel` copies every constant of the model and its tyres (also the
module constants of :mod:`vsc_plant.tyre` that the curves use) into float64 arrays at
construction, so the cached machine code holds no constant of another module. Later changes
to the model (``replace_tyres``, attributes) are not seen: build a new CompiledModel.

Cost: the first call compiles the kernel (several seconds); ``cache=True`` stores the machine
code in ``__pycache__`` next to this file (``compiled.*.nbi``/``*.nbc``), after which a new
process loads it in a fraction of a second. :class:`CompiledModel` makes that first call in its
constructor (:meth:`CompiledModel.warm_up`), so the first real step is not slow.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Sequence

import numba
import numpy as np

from vsc_plant import tyre as _tyre
from vsc_plant.model import N_STATES, LinearTyre, VehicleModel
from vsc_plant.tyre import Tyre

assert N_STATES == 16   # the kernel's state layout (indices of vsc_plant.model)

# ---- layout of the constant arrays --------------------------------------------------------------

#: Tyre constants (Tyre attributes), one row per wheel: the underscore slots of Tyre, in their
#: order, which the T_ indices below follow (T_KZ_EXP is the column of '_kz_exp'; a test holds
#: every T_ name to its field). A LinearTyre row holds its cornering stiffness at index 0.
TYRE_FIELDS = tuple(name for name in Tyre.__slots__ if name.startswith('_'))
(T_CY, T_KY, T_INV_A4, T_DY2, T_DY1, T_EYP1, T_EYP0, T_EYN1, T_EYN0,
 T_SHY1, T_SHY0, T_SVY1, T_SVY0,
 T_CZ, T_KZ2, T_KZ1, T_KZ_EXP, T_DZ2, T_DZ1,
 T_EZP2, T_EZP1, T_EZP0, T_EZN2, T_EZN1, T_EZN0, T_SHZ1, T_SHZ0, T_SVZ1, T_SVZ0,
 T_CX, T_KX2, T_KX1, T_KX_EXP, T_DX2, T_DX1,
 T_EXP2, T_EXP1, T_EXP0, T_EXN2, T_EXN1, T_EXN0, T_SHX1, T_SHX0, T_SVX1, T_SVX0) = range(45)
assert len(TYRE_FIELDS) == 45
T_C_ALPHA = 0   # LinearTyre

#: Per-wheel constants (VehicleModel attributes), one row per wheel FL, FR, RL, RR.
WHEEL_FIELDS = ('x_pos', 'y_pos', 'c_sigma', 'inv_sigma', 'roll_steer', 'compliance', 'front',
                'linear_tyre')
W_X, W_Y, W_C_SIGMA, W_INV_SIGMA, W_ROLL, W_COMPL, W_FRONT, W_LINEAR = range(8)

#: Body and global constants. The last six are module constants of vsc_plant.tyre / model
#: and the combined-slip flag (1.0 = longitudinal_model 'combined').
BODY_FIELDS = ('f0', 'r0', 'lt_long', 'lt_kf', 'lt_cf', 'lt_ayf', 'lt_kr', 'lt_cr', 'lt_ayr',
               'v_floor', 're', 'inv_Iw', 'f_rr', 'drag', 'roll_damp', 'm', 'k', 'Ixz', 'Iz',
               'a22', 'roll_r2', 'roll_spring',
               'KN_PER_N', 'DEG_PER_RAD', 'PERCENT_PER_UNIT', '_SLIP_FLOOR',
               '_DRIVE_SIGMA_FLOOR', 'two_pi', 'combined')
(B_F0, B_R0, B_LT_LONG, B_LT_KF, B_LT_CF, B_LT_AYF, B_LT_KR, B_LT_CR, B_LT_AYR,
 B_VFLOOR, B_RE, B_INV_IW, B_F_RR, B_DRAG, B_ROLL_DAMP, B_M, B_K, B_IXZ, B_IZ,
 B_A22, B_ROLL_R2, B_ROLL_SPRING,
 B_KN, B_DEG, B_PCT, B_SLIP_FLOOR, B_DRIVE_FLOOR, B_TWO_PI, B_COMBINED) = range(29)

#: Inputs array of the kernel: dt, delta, ax_held, ay_held, drive FL..RR, brake FL..RR.
I_DT, I_DELTA, I_AX, I_AY, I_DRIVE, I_BRAKE = 0, 1, 2, 3, 4, 8
N_INPUTS = 12

_PI = math.pi
_QUARTER_PI = 0.25 * math.pi       # CPython m_atan2 writes these as 0.25*Py_MATH_PI etc.
_THREE_QUARTER_PI = 0.75 * math.pi
_HALF_PI = 0.5 * math.pi
_T27 = 134217729.0                 # 2**27 + 1, Veltkamp-Dekker split (CPython vector_norm)
_DBL_MIN = sys.float_info.min      # 2**-1022, the smallest normal double
#: CPython 3.12 changed vector_norm's branch for a largest value below DBL_MIN (subnormal):
#: 3.11 divides by the maximum, 3.12 and later scale both values by 1/DBL_MIN and recurse.
#: The two differ in the last bit for some subnormal inputs (108 of the 500,010 pairs of
#: test_hypot_port_equals_math_hypot under Python 3.12.1), so the port follows the
#: interpreter it runs under (numba's cache is per Python version).
_SUBNORMAL_RESCALE = sys.version_info >= (3, 12)

_jit = numba.njit(cache=True)      # IEEE semantics: no fastmath; error_model='python'


# ---- CPython math-module semantics --------------------------------------------------------------

@_jit
def py_sin(x):
    """math.sin: ValueError for an infinity (CPython math_1: NaN result from a non-NaN)."""
    if math.isinf(x):
        raise ValueError('math domain error')
    return math.sin(x)


@_jit
def py_cos(x):
    """math.cos (see py_sin)."""
    if math.isinf(x):
        raise ValueError('math domain error')
    return math.cos(x)


@_jit
def py_tan(x):
    """math.tan (see py_sin)."""
    if math.isinf(x):
        raise ValueError('math domain error')
    return math.tan(x)


@_jit
def py_exp(x):
    """math.exp: OverflowError for an infinite result from a finite argument."""
    r = math.exp(x)
    if math.isinf(r) and math.isfinite(x):
        raise OverflowError('math range error')
    return r


@_jit
def py_atan2(y, x):
    """math.atan2: CPython's m_atan2 (its special values, then libm atan2)."""
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if math.isinf(y):
        if math.isinf(x):
            if math.copysign(1.0, x) == 1.0:
                return math.copysign(_QUARTER_PI, y)       # atan2(+-inf, +inf)
            return math.copysign(_THREE_QUARTER_PI, y)     # atan2(+-inf, -inf)
        return math.copysign(_HALF_PI, y)                  # atan2(+-inf, finite)
    if math.isinf(x) or y == 0.0:
        if math.copysign(1.0, x) == 1.0:
            return math.copysign(0.0, y)                   # atan2(+-y, +inf), atan2(+-0, +x)
        return math.copysign(_PI, y)                       # atan2(+-y, -inf), atan2(+-0, -x)
    return math.atan2(y, x)


@_jit
def _vector_norm2_scaled(a, b, max_e):
    """CPython 3.11 vector_norm for n = 2, finite a, b >= 0 whose larger one has the frexp
    exponent ``max_e``, at least -1023 (ported verbatim: every operation in its order)."""
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    scale = math.ldexp(1.0, -max_e)
    for x in (a, b):
        x *= scale
        t = x * _T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        oldcsum = csum
        csum += x
        frac1 += (oldcsum - csum) + x
        x = 2.0 * hi * lo
        oldcsum = csum
        csum += x
        frac2 += (oldcsum - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    x = h
    t = x * _T27
    hi = t - (t - x)
    lo = x - hi
    x = -hi * hi
    oldcsum = csum
    csum += x
    frac1 += (oldcsum - csum) + x
    x = -2.0 * hi * lo
    oldcsum = csum
    csum += x
    frac2 += (oldcsum - csum) + x
    x = -lo * lo
    oldcsum = csum
    csum += x
    frac3 += (oldcsum - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@_jit
def _vector_norm2(a, b, mx):
    """CPython's vector_norm for n = 2, finite a, b in [0, mx], mx > 0, of the interpreter
    this module runs under (see _SUBNORMAL_RESCALE for the one difference)."""
    max_e = math.frexp(mx)[1]
    if max_e >= -1023:
        return _vector_norm2_scaled(a, b, max_e)
    # max_e < -1023 (mx subnormal): ldexp(1.0, -max_e) would overflow
    if _SUBNORMAL_RESCALE:
        # 3.12 and later: make the values normal and recurse, which lands in the main branch
        # at once (mx / DBL_MIN >= 2**-52)
        return _DBL_MIN * _vector_norm2_scaled(a / _DBL_MIN, b / _DBL_MIN,
                                               math.frexp(mx / _DBL_MIN)[1])
    # 3.11: divide by max instead
    csum = 1.0
    frac1 = 0.0
    for x in (a, b):
        x /= mx
        x = x * x
        oldcsum = csum
        csum += x
        frac1 += (oldcsum - csum) + x
    return mx * math.sqrt(csum - 1.0 + frac1)


@_jit
def py_hypot(x, y):
    """math.hypot(x, y) of CPython (math_hypot + vector_norm; see _vector_norm2), not libm
    hypot."""
    a = abs(x)
    b = abs(y)
    mx = 0.0
    if a > mx:
        mx = a
    if b > mx:
        mx = b
    if math.isinf(mx):
        return mx
    if math.isnan(a) or math.isnan(b):
        return math.nan
    if mx == 0.0:
        return mx
    return _vector_norm2(a, b, mx)


@_jit
def py_remainder(x, y):
    """math.remainder(x, y): CPython's m_remainder and math_2's errors, bit for bit."""
    if math.isfinite(x) and math.isfinite(y):
        if y == 0.0:
            raise ValueError('math domain error')
        absx = abs(x)
        absy = abs(y)
        m = np.fmod(absx, absy)
        c = absy - m
        if m < c:
            r = m
        elif m > c:
            r = -c
        else:   # half way: choose the even multiple (all steps exact)
            r = m - 2.0 * np.fmod(0.5 * (absx - m), absy)
        return math.copysign(1.0, x) * r
    if math.isnan(x):
        return x
    if math.isnan(y):
        return y
    if math.isinf(x):
        raise ValueError('math domain error')
    return x


# ---- tyres (vsc_plant.tyre.Tyre and vsc_plant.model.LinearTyre) ---------------------------------

@_jit
def _fy0(t, alpha, fz, body):
    """Tyre.fy0 (= the Fy of Tyre.fy0_mz0)."""
    fz_kn = fz * body[B_KN]
    if fz_kn <= 0.0:
        return 0.0
    a = alpha * body[B_DEG]
    c = t[T_CY]
    d = fz_kn * (t[T_DY2] * fz_kn + t[T_DY1])
    cd = c * d
    if cd == 0.0:
        return t[T_SVY1] * fz_kn + t[T_SVY0]
    x = a + (t[T_SHY1] * fz_kn + t[T_SHY0])
    bx = t[T_KY] * py_sin(2.0 * math.atan(fz_kn * t[T_INV_A4])) / cd * x
    e = (t[T_EYP1] * fz_kn + t[T_EYP0]) if x >= 0.0 else (t[T_EYN1] * fz_kn + t[T_EYN0])
    return d * py_sin(c * math.atan(bx - e * (bx - math.atan(bx)))) + (t[T_SVY1] * fz_kn
                                                                         + t[T_SVY0])


@_jit
def _fy0_mz0(t, alpha, fz, body):
    """Tyre.fy0_mz0."""
    fz_kn = fz * body[B_KN]
    if fz_kn <= 0.0:
        return 0.0, 0.0
    fy = _fy0(t, alpha, fz, body)
    a = alpha * body[B_DEG]
    c = t[T_CZ]
    d = (t[T_DZ2] * fz_kn + t[T_DZ1]) * fz_kn
    cd = c * d
    if cd == 0.0:
        return fy, t[T_SVZ1] * fz_kn + t[T_SVZ0]
    x = a + (t[T_SHZ1] * fz_kn + t[T_SHZ0])
    bx = (t[T_KZ2] * fz_kn + t[T_KZ1]) * fz_kn * py_exp(t[T_KZ_EXP] * fz_kn) / cd * x
    e = ((t[T_EZP2] * fz_kn + t[T_EZP1]) * fz_kn + t[T_EZP0] if x >= 0.0
         else (t[T_EZN2] * fz_kn + t[T_EZN1]) * fz_kn + t[T_EZN0])
    return fy, d * py_sin(c * math.atan(bx - e * (bx - math.atan(bx)))) + (t[T_SVZ1] * fz_kn
                                                                             + t[T_SVZ0])


@_jit
def _linear_fx(t, kappa, fz, slip_stiffness, body):
    """Tyre.linear_fx: C_sigma kappa saturated at +-|D| of Fx; 0 for fz <= 0."""
    fz_kn = fz * body[B_KN]
    if fz_kn <= 0.0:
        return 0.0
    limit = abs((t[T_DX2] * fz_kn + t[T_DX1]) * fz_kn)
    f = slip_stiffness * kappa
    if f > limit:
        return limit
    if f < -limit:
        return -limit
    return f


@_jit
def _combined(t, kappa, alpha, fz, body):
    """Tyre.combined (and vsc_plant.tyre.combined_at): (Fx, Fy, Mz) under combined slip."""
    fz_kn = fz * body[B_KN]
    if fz_kn <= 0.0:
        return 0.0, 0.0, 0.0
    q = 1.0 + kappa
    if q < 0.0:
        q = 0.0
    tn = py_tan(alpha)
    h = py_hypot(kappa, tn)
    if h < body[B_SLIP_FLOOR]:
        h = body[B_SLIP_FLOOR]
    if kappa < 0.0:
        kappa_eq = -h / (q + h)
    else:
        den = q - h
        floor = body[B_DRIVE_FLOOR] * q
        kappa_eq = h / (den if den > floor else floor)
    a = py_atan2(h, q) * body[B_DEG]
    if tn < 0.0:
        a = -a

    # Fx0 at kappa_eq
    c = t[T_CX]
    d = (t[T_DX2] * fz_kn + t[T_DX1]) * fz_kn
    cd = c * d
    if cd == 0.0:
        fx0 = t[T_SVX1] * fz_kn + t[T_SVX0]
    else:
        x = kappa_eq * body[B_PCT] + (t[T_SHX1] * fz_kn + t[T_SHX0])
        bx = (t[T_KX2] * fz_kn + t[T_KX1]) * fz_kn * py_exp(t[T_KX_EXP] * fz_kn) / cd * x
        e = ((t[T_EXP2] * fz_kn + t[T_EXP1]) * fz_kn + t[T_EXP0] if x >= 0.0
             else (t[T_EXN2] * fz_kn + t[T_EXN1]) * fz_kn + t[T_EXN0])
        fx0 = (d * py_sin(c * math.atan(bx - e * (bx - math.atan(bx))))
               + (t[T_SVX1] * fz_kn + t[T_SVX0]))
    fx = abs(kappa) / h * fx0

    wy = abs(tn) / h
    # Fy0 at alpha_eq
    c = t[T_CY]
    d = fz_kn * (t[T_DY2] * fz_kn + t[T_DY1])
    cd = c * d
    if cd == 0.0:
        fy = wy * (t[T_SVY1] * fz_kn + t[T_SVY0])
    else:
        x = a + (t[T_SHY1] * fz_kn + t[T_SHY0])
        bx = t[T_KY] * py_sin(2.0 * math.atan(fz_kn * t[T_INV_A4])) / cd * x
        e = ((t[T_EYP1] * fz_kn + t[T_EYP0]) if x >= 0.0
             else (t[T_EYN1] * fz_kn + t[T_EYN0]))
        fy = wy * (d * py_sin(c * math.atan(bx - e * (bx - math.atan(bx))))
                   + (t[T_SVY1] * fz_kn + t[T_SVY0]))

    # Mz0 at alpha_eq
    c = t[T_CZ]
    d = (t[T_DZ2] * fz_kn + t[T_DZ1]) * fz_kn
    cd = c * d
    if cd == 0.0:
        return fx, fy, wy * (t[T_SVZ1] * fz_kn + t[T_SVZ0])
    x = a + (t[T_SHZ1] * fz_kn + t[T_SHZ0])
    bx = (t[T_KZ2] * fz_kn + t[T_KZ1]) * fz_kn * py_exp(t[T_KZ_EXP] * fz_kn) / cd * x
    e = ((t[T_EZP2] * fz_kn + t[T_EZP1]) * fz_kn + t[T_EZP0] if x >= 0.0
         else (t[T_EZN2] * fz_kn + t[T_EZN1]) * fz_kn + t[T_EZN0])
    return fx, fy, wy * (d * py_sin(c * math.atan(bx - e * (bx - math.atan(bx))))
                         + (t[T_SVZ1] * fz_kn + t[T_SVZ0]))


# ---- the model (vsc_plant.model.VehicleModel) ---------------------------------------------------

@_jit
def _normal_loads(phi, phi_dot, ax, ay, body):
    """VehicleModel.normal_loads."""
    dl = body[B_LT_LONG] * ax
    df = body[B_LT_KF] * phi + body[B_LT_CF] * phi_dot + body[B_LT_AYF] * ay
    dr = body[B_LT_KR] * phi + body[B_LT_CR] * phi_dot + body[B_LT_AYR] * ay
    f0 = body[B_F0]
    r0 = body[B_R0]
    fl = f0 - dl - df
    fr = f0 - dl + df
    rl = r0 + dl - dr
    rr = r0 + dl + dr
    return (fl if fl > 0.0 else 0.0, fr if fr > 0.0 else 0.0,
            rl if rl > 0.0 else 0.0, rr if rr > 0.0 else 0.0)


@_jit
def _held(x, inputs, wheels, tyres, body, fz, steer, cs, sn):
    """VehicleModel.held into ``fz``, ``steer``, ``cs``, ``sn`` (four wheels each)."""
    phi = x[6]
    loads = _normal_loads(phi, x[7], inputs[I_AX], inputs[I_AY], body)
    for i in range(4):
        w = wheels[i]
        t = tyres[i]
        c_i = w[W_COMPL]
        fzi = loads[i]
        fz[i] = fzi
        if c_i == 0.0:
            fy0 = 0.0
        elif w[W_LINEAR] != 0.0:
            fy0 = t[T_C_ALPHA] * x[12 + i]
        else:
            fy0 = _fy0(t, x[12 + i], fzi, body)
        st = c_i * fy0 + w[W_ROLL] * phi
        if w[W_FRONT] != 0.0:
            st += inputs[I_DELTA]
        steer[i] = st
        if st != 0.0:
            cs[i] = py_cos(st)
            sn[i] = py_sin(st)
        else:
            cs[i] = 1.0
            sn[i] = 0.0


@_jit
def _derivatives(x, inputs, spin_dir, wheels, tyres, body, fz, steer, cs, sn, dx):
    """VehicleModel._rates into ``dx`` (every element written), with what _held holds."""
    u = x[3]
    v = x[4]
    r = x[5]
    phi = x[6]
    p = x[7]
    vfloor = body[B_VFLOOR]
    re = body[B_RE]
    inv_iw = body[B_INV_IW]
    f_rr = body[B_F_RR]
    combined = body[B_COMBINED] != 0.0
    sum_fx = 0.0
    sum_fy = 0.0
    sum_mz = 0.0
    for i in range(4):
        w = wheels[i]
        t = tyres[i]
        xi = w[W_X]
        yi = w[W_Y]
        linear_tyre = w[W_LINEAR] != 0.0
        fzi = fz[i]
        csi = cs[i]
        sni = sn[i]
        alpha = x[12 + i]
        vxb = u - r * yi
        vyb = v + r * xi
        if steer[i] != 0.0:
            vx = vxb * csi + vyb * sni
            vy = vyb * csi - vxb * sni
        else:
            vx = vxb
            vy = vyb
        vabs = vx if vx >= 0.0 else -vx
        denom = vabs if vabs > vfloor else vfloor
        kappa = (x[8 + i] * re - vx) / denom
        alpha_kin = -py_atan2(vy, denom)
        if combined:
            # (a LinearTyre with combined is refused by CompiledModel)
            fx, fy, mz = _combined(t, kappa, alpha, fzi, body)
        elif linear_tyre:
            fx = w[W_C_SIGMA] * kappa
            fy = t[T_C_ALPHA] * alpha
            mz = 0.0
        else:
            fx = _linear_fx(t, kappa, fzi, w[W_C_SIGMA], body)
            fy, mz = _fy0_mz0(t, alpha, fzi, body)
        dx[12 + i] = denom * w[W_INV_SIGMA] * (alpha_kin - alpha)
        t_net = inputs[I_DRIVE + i] - fx * re
        t_res = inputs[I_BRAKE + i] + f_rr * fzi
        direction = spin_dir[i]
        if direction > 0:
            dx[8 + i] = (t_net - t_res) * inv_iw
        elif direction < 0:
            dx[8 + i] = (t_net + t_res) * inv_iw
        elif t_res < abs(t_net):
            dx[8 + i] = (t_net - math.copysign(t_res, t_net)) * inv_iw
        else:
            dx[8 + i] = 0.0                    # held locked
        fxb = fx * csi - fy * sni
        fyb = fx * sni + fy * csi
        sum_fx += fxb
        sum_fy += fyb
        sum_mz += xi * fyb - yi * fxb + mz

    q_u = sum_fx - body[B_DRAG] * u * abs(u)
    q_v = sum_fy
    q_r = sum_mz
    q_phi = -body[B_ROLL_DAMP] * p
    m = body[B_M]
    k = body[B_K]
    Ixz = body[B_IXZ]
    ru = q_u + m * r * v - 2.0 * k * r * p
    rv = q_v - m * r * u - k * r * r * phi
    rr = q_r + k * phi * r * v
    rp = q_phi + k * r * u + body[B_ROLL_R2] * r * r * phi - body[B_ROLL_SPRING] * phi
    kphi = k * phi
    a11 = body[B_IZ] - kphi * kphi / m
    a22 = body[B_A22]
    b1 = rr - kphi * ru / m
    b2 = rp + k * rv / m
    det = a11 * a22 - Ixz * Ixz
    r_dot = (b1 * a22 + Ixz * b2) / det
    phi_ddot = (a11 * b2 + Ixz * b1) / det
    u_dot = (ru - kphi * r_dot) / m
    v_dot = (rv + k * phi_ddot) / m

    psi = x[2]
    c = py_cos(psi)
    s = py_sin(psi)
    dx[0] = u * c - v * s
    dx[1] = u * s + v * c
    dx[2] = r
    dx[3] = u_dot
    dx[4] = v_dot
    dx[5] = r_dot
    dx[6] = p
    dx[7] = phi_ddot


@_jit
def rk4_step(x, inputs, wheels, tyres, body):
    """VehicleModel.step on float64 arrays: ``x`` (16 states), ``inputs`` (see I_DT ...) and
    the constant tables of :class:`CompiledModel`; returns the new state (a new array)."""
    if x.shape[0] != 16 or inputs.shape[0] != 12:
        raise ValueError('rk4_step: x must have 16 elements and inputs 12')
    dt = inputs[I_DT]
    spin_dir = np.empty(4, np.int64)
    for i in range(4):
        a = x[8 + i]
        spin_dir[i] = (1 if a > 0.0 else 0) - (1 if a < 0.0 else 0)
    k1 = np.empty(16)
    k2 = np.empty(16)
    k3 = np.empty(16)
    k4 = np.empty(16)
    xs = np.empty(16)
    fz = np.empty(4)
    steer = np.empty(4)
    cs = np.empty(4)
    sn = np.empty(4)
    _held(x, inputs, wheels, tyres, body, fz, steer, cs, sn)
    _derivatives(x, inputs, spin_dir, wheels, tyres, body, fz, steer, cs, sn, k1)
    h2 = 0.5 * dt
    for j in range(16):
        xs[j] = x[j] + h2 * k1[j]
    _derivatives(xs, inputs, spin_dir, wheels, tyres, body, fz, steer, cs, sn, k2)
    for j in range(16):
        xs[j] = x[j] + h2 * k2[j]
    _derivatives(xs, inputs, spin_dir, wheels, tyres, body, fz, steer, cs, sn, k3)
    for j in range(16):
        xs[j] = x[j] + dt * k3[j]
    _derivatives(xs, inputs, spin_dir, wheels, tyres, body, fz, steer, cs, sn, k4)
    h6 = dt / 6.0
    new = np.empty(16)
    for j in range(16):
        new[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(8, 12):
        old = x[j]
        now = new[j]
        if (old > 0.0 and 0.0 > now) or (old < 0.0 and 0.0 < now) or (old == 0.0
                                                                     and k1[j] == 0.0):
            new[j] = 0.0
    new[2] = py_remainder(new[2], body[B_TWO_PI])
    return new


# ---- the Python face ----------------------------------------------------------------------------

def _tyre_row(tyre) -> np.ndarray:
    row = np.zeros(len(TYRE_FIELDS))
    if type(tyre) is Tyre:
        row[:] = [float(getattr(tyre, name)) for name in TYRE_FIELDS]
    elif type(tyre) is LinearTyre:
        row[T_C_ALPHA] = float(tyre.c_alpha)
    else:
        raise TypeError(f'CompiledModel: tyre {tyre!r} of type {type(tyre).__name__} is not '
                        f'supported; the compiled kernel implements exactly Tyre '
                        f'(vsc_plant.tyre) and LinearTyre (vsc_plant.model): use the Python '
                        f'VehicleModel for other tyre objects')
    return row


class CompiledModel:
    """The RK4 step of a :class:`VehicleModel` as one numba kernel (see module docstring).

    ``CompiledModel(model)`` copies the model's constants (a snapshot: later changes to
    ``model`` are not seen) and compiles the kernel (or loads it from the cache) unless
    ``warm_up=False``. :meth:`step` has the signature and the results of
    :meth:`VehicleModel.step`. Raises TypeError for a tyre that is neither a
    :class:`~vsc_plant.tyre.Tyre` nor a :class:`~vsc_plant.model.LinearTyre` (exactly those
    classes), ValueError for a LinearTyre with ``longitudinal_model='combined'``.
    """

    def __init__(self, model: VehicleModel, warm_up: bool = True) -> None:
        if not isinstance(model, VehicleModel):
            raise TypeError(f'CompiledModel: expected a VehicleModel, got {type(model).__name__}')
        self.model = model
        tyres = tuple(model.tyres)
        if len(tyres) != 4:
            raise ValueError(f'CompiledModel: expected 4 tyres, got {len(tyres)}')
        rows = [_tyre_row(t) for t in tyres]
        if model.combined and any(type(t) is LinearTyre for t in tyres):
            raise ValueError("the linear tyre has no combined-slip model: use longitudinal_model "
                             "'linear'")
        self.tyres = np.ascontiguousarray(rows, dtype=np.float64)
        self.wheels = np.array(
            [[model.x_pos[i], model.y_pos[i], model.c_sigma[i], 1.0 / model.sigma[i],
              model.roll_steer[i], model.compliance[i], 1.0 if i < 2 else 0.0,
              1.0 if type(tyres[i]) is LinearTyre else 0.0] for i in range(4)],
            dtype=np.float64)
        f0, _, r0, _ = model.fz_static
        self.body = np.array(
            [f0, r0, model.lt_long, model.lt_kf, model.lt_cf, model.lt_ayf, model.lt_kr,
             model.lt_cr, model.lt_ayr, model.v_floor, model.re, model.inv_Iw, model.f_rr,
             model.drag, model.roll_damp, model.m, model.k, model.Ixz, model.Iz, model.a22,
             model.roll_r2, model.roll_spring,
             _tyre.KN_PER_N, _tyre.DEG_PER_RAD, _tyre.PERCENT_PER_UNIT, _tyre._SLIP_FLOOR,
             _tyre._DRIVE_SIGMA_FLOOR, 2.0 * math.pi, 1.0 if model.combined else 0.0],
            dtype=np.float64)
        assert self.body.shape == (len(BODY_FIELDS),)
        self.warm_up_seconds: float | None = None
        if warm_up:
            self.warm_up()

    def warm_up(self) -> float:
        """Compile the kernel (or load it from the cache) by one step from straight running;
        returns the seconds it took (also kept in ``warm_up_seconds``)."""
        t0 = time.perf_counter()
        self.step(self.model.initial_state(20.0), 1e-3, 0.0, (0.0,) * 4, (0.0,) * 4, 0.0, 0.0)
        self.warm_up_seconds = time.perf_counter() - t0
        return self.warm_up_seconds

    def step(self, x: Sequence[float], dt: float, delta: float, drive: Sequence[float],
             brake: Sequence[float], ax_held: float, ay_held: float) -> list[float]:
        """One RK4 step, exactly :meth:`VehicleModel.step`; returns the new state (a list)."""
        d0, d1, d2, d3 = drive
        b0, b1, b2, b3 = brake
        inputs = np.array((dt, delta, ax_held, ay_held, d0, d1, d2, d3, b0, b1, b2, b3),
                          dtype=np.float64)
        return rk4_step(np.array(x, dtype=np.float64), inputs, self.wheels, self.tyres,
                        self.body).tolist()

