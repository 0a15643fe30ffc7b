"""Plain NumPy reference implementation of the ephc physics (the test oracle).

Written from `docs/equations.md` sections 1-7 and ``docs/decisions.md`` (docs/decisions.md#delay-memory, #first-call, #feedback-gate, #mat156-constants, #default-curves, #curve-lookup, #hatze-guards, #input-checks) only,
independently of the C++ core; it imports nothing from ``ephc._core``.  The C++
core, the C ABI and the exported C file are compared against this module to
1e-12 relative (docs/equations.md#step), so every hot-path formula below is written exactly as
docs/equations.md and docs/decisions.md state it, in the same order of operations.

Units: SI (m, s, Pa, N) by default, but every function is unit-agnostic as long
as the inputs are consistent.  Shapes: "(n,)" is one value per muscle.

Sources (docs/equations.md, "Sources"):
- Hatze H. (1977) A myocybernetic control model of skeletal muscle. Biol. Cybern.
- Kistemaker D.A. et al. (2006) J. Neurophysiol. 95:2898-2912 (hybrid EP control).
- Haeufle D.F.B. et al. (2014) J. Biomech. 47:1531-1536 (curve forms).
- LS-DYNA Keyword User's Manual Vol. II, *MAT_MUSCLE (*MAT_156), R17 text.
- Martynenko O.V., Neininger F.T., Schmitt S. (2019) 26th ESV Conference, paper 19-000215 (the paper;
  CITATION.cff): hybrid muscle controller for an active HBM, Eq. 1-5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

__all__ = [
    "curve_value",
    "curve_slope",
    "flat_curve",
    "transform_curve",
    "hatze_preset",
    "hatze_rho",
    "hatze_activation",
    "hatze_calcium_inverse",
    "calcium_step",
    "haeufle_force_length",
    "haeufle_force_velocity",
    "haeufle_passive",
    "exponential_passive",
    "default_force_length_table",
    "default_force_velocity_table",
    "default_passive_table",
    "default_material",
    "mat156_stress",
    "DelayLine",
    "StepResult",
    "Controller",
    "L_REL_GUARD",
]

#: docs/decisions.md#hatze-guards: Hatze's l_rel is clamped into [L_REL_GUARD, l_rho - L_REL_GUARD] before rho.
L_REL_GUARD = 1e-6

_MODES = ("paper", "ehtm")
_INTEGRATORS = ("exact", "euler")
_RATE_FORMS = ("r17", "engineering")
_PASSIVE_FORMS = ("curve", "exponential")


def _clip(values, low, high):
    """min(max(values, low), high) elementwise: np.clip's result without its wrapper's cost."""
    return np.minimum(np.maximum(values, low), high)


# ----------------------------------------------------------------------------
# input checks (docs/decisions.md#input-checks)
# ----------------------------------------------------------------------------
def _fail_first(name, values, ok, rule, indexed):
    """Raise ValueError for the first entry of ``values`` where ``ok`` is False.

    Message format of docs/decisions.md#input-checks: ``l_opt[12] = -0.1 is out of range: must be finite and > 0``.
    """
    ok = np.asarray(ok, dtype=bool)
    if ok.all():
        return
    values = np.atleast_1d(np.asarray(values, dtype=float))
    ok = np.broadcast_to(ok, values.shape)
    bad = np.flatnonzero(~ok)
    if bad.size:
        i = int(bad[0])
        label = f"{name}[{i}]" if indexed else name
        raise ValueError(f"{label} = {float(values.flat[i])!r} is out of range: {rule}")


def _check_positive(name, values, indexed=True):
    v = np.asarray(values, dtype=float)
    _fail_first(name, v, np.isfinite(v) & (v > 0), "must be finite and > 0", indexed)


def _check_nonnegative(name, values, indexed=True):
    v = np.asarray(values, dtype=float)
    _fail_first(name, v, np.isfinite(v) & (v >= 0), "must be finite and >= 0", indexed)


def _check_finite(name, values, indexed=True):
    v = np.asarray(values, dtype=float)
    _fail_first(name, v, np.isfinite(v), "must be finite", indexed)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"{name} = {value!r} is not valid: must be one of {', '.join(map(repr, choices))}")


def _as_curve_arrays(x, y, name="curve"):
    """Validate and return (x, y) float arrays of a piecewise-linear curve (docs/equations.md#curves)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or y.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"{name}: x and y must be 1-D arrays of the same length, got shapes {x.shape} and {y.shape}")
    if x.size < 2:
        raise ValueError(f"{name}: needs at least 2 points, got {x.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name}: abscissae and ordinates must be finite")
    if not np.all(np.diff(x) > 0):
        i = int(np.flatnonzero(~(np.diff(x) > 0))[0])
        raise ValueError(
            f"{name}: abscissae must be strictly increasing, x[{i}] = {x[i]!r} >= x[{i + 1}] = {x[i + 1]!r}"
        )
    return x, y


def _curve_of(obj, name):
    """(x, y) arrays of a curve-like field: an object with .x/.y, or a number c (docs/decisions.md#mat156-constants: flat (0, c), (1, c))."""
    if hasattr(obj, "x") and hasattr(obj, "y"):
        return _as_curve_arrays(obj.x, obj.y, name)
    if np.ndim(obj) == 0 and obj is not None:
        c = float(obj)
        return _as_curve_arrays([0.0, 1.0], [c, c], name)
    raise ValueError(f"{name}: expected an object with .x and .y arrays or a number, got {obj!r}")


# ----------------------------------------------------------------------------
# docs/equations.md#curves: curves
# ----------------------------------------------------------------------------
def _segment_index(x, q):
    """Index i of the segment [x[i], x[i+1]] used for q (docs/decisions.md#curve-lookup).

    The segment to the right of a breakpoint is used (x[i] <= q < x[i+1]);
    below x[0] the first segment, at or above x[-1] the last segment.
    """
    i = np.searchsorted(x, q, side="right") - 1
    return _clip(i, 0, x.size - 2)


def curve_value(x, y, q):
    """Piecewise-linear curve value y(q) (docs/equations.md#curves, *DEFINE_CURVE semantics; docs/decisions.md#curve-lookup exact look-up).

    x: strictly increasing abscissae (m,), m >= 2, already transformed
       (x = SFA a + OFFA); y: ordinates (m,), already transformed (y = SFO o + OFFO).
    q: query abscissae, any shape.
    Returns an array of q's shape: on segment i,
    ``y[i] + s_i * (q - x[i])`` with ``s_i = (y[i+1] - y[i]) / (x[i+1] - x[i])``;
    outside [x[0], x[-1]] the end segment is extended (linear extrapolation with
    the end segment's slope, LS-DYNA behaviour).  At a breakpoint the segment to
    its right is used, which gives y[i] exactly.
    """
    x, y = _as_curve_arrays(x, y)
    q = np.asarray(q, dtype=float)
    i = _segment_index(x, q)
    slope = (y[i + 1] - y[i]) / (x[i + 1] - x[i])
    return y[i] + slope * (q - x[i])


def curve_slope(x, y, q):
    """Slope dy/dx of the piecewise-linear curve at q (docs/equations.md#curves, docs/decisions.md#feedback-gate, #curve-lookup).

    x, y: as in :func:`curve_value`; q: any shape.  Returns the slope of the
    segment containing q: the right-hand slope at a breakpoint, the end
    segment's slope outside the abscissa range (consistent with the linear
    extrapolation) and the last segment's slope at x[-1].
    """
    x, y = _as_curve_arrays(x, y)
    q = np.asarray(q, dtype=float)
    i = _segment_index(x, q)
    return (y[i + 1] - y[i]) / (x[i + 1] - x[i])


class _Table:
    """A validated curve (x, y) and its segment slopes, for repeated vectorised look-ups.

    value(q) gives exactly the result of :func:`curve_value` (same segment rule
    docs/decisions.md#curve-lookup, same expression y[i] + s_i (q - x[i]) with s_i = (y[i+1] - y[i]) /
    (x[i+1] - x[i])) without re-validating x and y each call.  How the segment
    is found depends only on cost, never on the result:
    - few queries: np.searchsorted, as curve_value;
    - equally spaced abscissae (every x[i] within h / 10 of x[0] + i h): the
      segment estimate floor((q - x[0]) / h) is off by at most one, and one
      comparison with each neighbouring breakpoint corrects it (O(1) per query);
    - otherwise np.interp, which finds the same segment and evaluates the same
      expression inside [x[0], x[-1]) (it returns y[i] itself at a breakpoint,
      which is that expression's value); at and beyond the ends, where
      np.interp clamps, the end segment is extrapolated as in curve_value.
    A flat curve (all y equal) is that constant (y + 0 (q - x) for finite q).
    """

    __slots__ = ("x", "y", "slope", "last", "flat", "uniform", "inv_spacing", "x_right", "x_left", "x_inner")
    SMALL = 200  # below this many queries a binary search is the cheapest

    def __init__(self, x, y):
        self.x, self.y = x, y
        self.slope = (y[1:] - y[:-1]) / (x[1:] - x[:-1])
        self.last = x.size - 2
        self.flat = bool(np.all(y == y[0]))
        spacing = (x[-1] - x[0]) / (x.size - 1)
        self.uniform = bool(np.max(np.abs(x - (x[0] + np.arange(x.size) * spacing))) <= 0.1 * spacing)
        self.inv_spacing = 1.0 / spacing
        # the breakpoints the index correction compares with; the end segments
        # extend to -inf / +inf (docs/decisions.md#curve-lookup), so their outer ends never move the index
        self.x_right = np.concatenate((x[1:-1], [np.inf]))  # x[i + 1] for segment i
        self.x_left = np.concatenate(([-np.inf], x[1:-1]))  # x[i] for segment i
        self.x_inner = x[1:-1].copy()

    def segment(self, q):
        """_segment_index(x, q): the number of inner breakpoints x[1] .. x[-2] at or below q
        is clip(searchsorted(x, q, "right") - 1, 0, len(x) - 2), in one search."""
        return self.x_inner.searchsorted(q, side="right")

    def _exact(self, q):
        i = self.segment(q)
        return self.y.take(i) + self.slope.take(i) * (q - self.x.take(i))

    def _uniform_segment(self, q):
        i = _clip((q - self.x[0]) * self.inv_spacing, 0.0, float(self.last)).astype(np.intp)
        step_right = self.x_right.take(i) <= q  # estimate one segment too far left
        i -= self.x_left.take(i) > q  # one too far right
        i += step_right
        return i

    def value(self, q):
        """y(q) for q of shape (k,) (finite)."""
        if self.flat:
            return np.full(q.shape, self.y[0])
        if q.size < self.SMALL:
            return self._exact(q)
        if self.uniform:
            i = self._uniform_segment(q)
            return self.y.take(i) + self.slope.take(i) * (q - self.x.take(i))
        out = np.interp(q, self.x, self.y)
        outside = (q < self.x[0]) | (q >= self.x[-1])
        if outside.any():
            out[outside] = self._exact(q[outside])
        return out


def flat_curve(value):
    """The flat two-point curve (0, c), (1, c) that stands for the constant c (docs/decisions.md#mat156-constants).

    Returns a SimpleNamespace with float arrays .x and .y of shape (2,).
    """
    c = float(value)
    return SimpleNamespace(x=np.array([0.0, 1.0]), y=np.array([c, c]))


def transform_curve(abscissa, ordinate, sfa=1.0, offa=0.0, sfo=1.0, offo=0.0):
    """Apply the *DEFINE_CURVE scale and offset (docs/equations.md#curves): x = SFA a + OFFA, y = SFO o + OFFO.

    abscissa, ordinate: raw curve data (m,).  Returns (x, y) float arrays (m,).
    """
    a = np.asarray(abscissa, dtype=float)
    o = np.asarray(ordinate, dtype=float)
    return sfa * a + offa, sfo * o + offo


# ----------------------------------------------------------------------------
# docs/equations.md#hatze: Hatze activation dynamics (paper Eq. 3-5)
# ----------------------------------------------------------------------------
def hatze_preset(name="paper"):
    """Hatze parameter set as a SimpleNamespace(m, rho_c, l_rho, nu, a_min) (docs/equations.md#hatze).

    "paper": m = 10 1/s, rho_c = 9.10, l_rho = 2.9, nu = 2, a_min = 0.005.
    "kistemaker2006" (EHTM, Haeufle): m = 11.3 1/s, rho_c = 1.37e-4 * 5.27e4 = 7.2199,
    l_rho = 2.9, nu = 3, a_min = 0.005.
    """
    if name == "paper":
        return SimpleNamespace(m=10.0, rho_c=9.10, l_rho=2.9, nu=2.0, a_min=0.005)
    if name == "kistemaker2006":
        return SimpleNamespace(m=11.3, rho_c=7.2199, l_rho=2.9, nu=3.0, a_min=0.005)
    _check_choice("preset", name, ("paper", "kistemaker2006"))


def hatze_rho(rel_length, rho_c, l_rho):
    """Hatze's length dependency rho(l_rel) = rho_c (l_rho - 1) / (l_rho / l_rel - 1) (docs/equations.md#hatze, paper Eq. 5).

    rel_length: l_CErel = l / l_opt [-], any shape; rho_c [-], l_rho [-]: scalars or
    arrays broadcasting with rel_length.  l_rel is first clamped into
    [1e-6, l_rho - 1e-6] (docs/decisions.md#hatze-guards), since rho is singular at l_rho.  Returns rho [-].
    """
    l_rho = np.asarray(l_rho, dtype=float)
    l_rel = _clip(np.asarray(rel_length, dtype=float), L_REL_GUARD, l_rho - L_REL_GUARD)
    return rho_c * (l_rho - 1.0) / (l_rho / l_rel - 1.0)


def hatze_activation(calcium, rel_length, params):
    """Hatze activation a = (a_min + (rho gamma)^nu) / (1 + (rho gamma)^nu) (docs/equations.md#hatze, paper Eq. 5).

    calcium: gamma [-] in [0, 1], any shape; rel_length: l / l_opt [-] (broadcasts);
    params: object with attributes m, rho_c, l_rho, nu, a_min (scalars or arrays
    that broadcast, e.g. (n,)).  Returns the activation a [-].
    """
    rho = hatze_rho(rel_length, params.rho_c, params.l_rho)
    power = (rho * np.asarray(calcium, dtype=float)) ** np.asarray(params.nu, dtype=float)
    return (params.a_min + power) / (1.0 + power)


def hatze_calcium_inverse(activation, rel_length, params):
    """Steady-state inverse of Hatze: gamma = ((a - a_min)/(1 - a))^(1/nu) / rho(l_rel) (docs/equations.md#hatze, docs/decisions.md#hatze-guards).

    activation: a [-], any shape, each strictly inside (a_min, 1); rel_length:
    l / l_opt [-] (broadcasts); params as in :func:`hatze_activation`.
    Returns gamma [-]; it may exceed 1 (an activation the muscle cannot reach at
    that length).  Raises ValueError if any a is outside a_min < a < 1.
    """
    a = np.asarray(activation, dtype=float)
    a_min = np.asarray(params.a_min, dtype=float)
    ok = np.isfinite(a) & (a > a_min) & (a < 1.0)
    _fail_first("activation", a, ok, "must satisfy a_min < a < 1", indexed=a.ndim > 0)
    rho = hatze_rho(rel_length, params.rho_c, params.l_rho)
    return ((a - a_min) / (1.0 - a)) ** (1.0 / np.asarray(params.nu, dtype=float)) / rho


def calcium_step(calcium, stimulation, m, dt, integrator="exact"):
    """One step of dgamma/dt = m (u - gamma) with u held (docs/equations.md#hatze, paper Eq. 3-4, docs/decisions.md#hatze-guards).

    calcium: gamma at the start of the step [-]; stimulation: u held over the
    step [-]; m: Hatze frequency constant [1/s]; dt: step [s] (> 0); all broadcast.
    integrator: "exact"  gamma = u + (gamma - u) exp(-m dt)  (default, stable);
                "euler"  gamma = gamma + dt m (u - gamma)      (paper Eq. 4).
    The result is clamped into [0, 1] (docs/decisions.md#hatze-guards).  Returns the new gamma.
    """
    _check_choice("integrator", integrator, _INTEGRATORS)
    gamma = np.asarray(calcium, dtype=float)
    u = np.asarray(stimulation, dtype=float)
    m = np.asarray(m, dtype=float)
    if integrator == "exact":
        new = u + (gamma - u) * np.exp(-m * dt)
    else:
        new = gamma + dt * m * (u - gamma)
    return _clip(new, 0.0, 1.0)


# ----------------------------------------------------------------------------
# docs/equations.md#mat156: Haeufle et al. (2014) closed forms and the built-in exponential
# ----------------------------------------------------------------------------
def haeufle_force_length(stretch, d_w_asc=0.35, d_w_des=0.35, nu_asc=3.0, nu_des=1.5):
    """Force-length relation SVS(lam_s) = exp(-|(lam_s - 1)/dW|^nu) (docs/equations.md#mat156, Haeufle 2014).

    stretch: lam_s = l / l_opt [-], any shape.  The ascending limb (lam_s < 1)
    uses d_w_asc, nu_asc; the descending limb (lam_s >= 1) d_w_des, nu_des.
    Returns the normalised force [-].
    """
    lam = np.asarray(stretch, dtype=float)
    ascending = lam < 1.0
    d_w = np.where(ascending, d_w_asc, d_w_des)
    nu = np.where(ascending, nu_asc, nu_des)
    return np.exp(-(np.abs((lam - 1.0) / d_w) ** nu))


def haeufle_force_velocity(rate, a_rel0=0.25, s_ecc=2.0, f_ecc=1.5):
    """Force-velocity relation SVR(v_n) (docs/equations.md#mat156, Haeufle 2014), v_n = normalized rate, shortening < 0.

    rate: v_n [-], any shape.
    v_n <= 0:  A (1 + v_n) / (A - v_n),  A = a_rel0  (concentric hyperbola);
    v_n > 0:   F_ecc - (F_ecc - 1) / (1 + S_ecc (1 + A) v_n / (A (F_ecc - 1)))  (eccentric).
    The force-velocity law's domain is v_n >= -1; for v_n < -1 (faster than the maximum
    shortening rate) this returns 0, which is also what the default table
    (docs/decisions.md#default-curves, flat at 0 from -2 to -1) gives.  Returns the normalised force [-].
    """
    v = np.asarray(rate, dtype=float)
    A = a_rel0
    concentric = A * (1.0 + v) / (A - np.minimum(v, 0.0))
    eccentric = f_ecc - (f_ecc - 1.0) / (1.0 + s_ecc * (1.0 + A) * np.maximum(v, 0.0) / (A * (f_ecc - 1.0)))
    value = np.where(v <= 0.0, concentric, eccentric)
    return np.where(v < -1.0, 0.0, value)


def haeufle_passive(stretch, l0=0.9, nu_pee=2.5, f_pee=2.0, d_w_des=0.35):
    """Parallel elastic stress SSP(lam_s) = F_pee ((lam_s - L0)/(1 + dW_des - L0))^nu_pee (docs/equations.md#mat156).

    stretch: lam_s [-], any shape.  0 for lam_s < L0.  Returns stress / PIS [-].
    """
    lam = np.asarray(stretch, dtype=float)
    base = np.maximum(lam - l0, 0.0) / (1.0 + d_w_des - l0)
    return np.where(lam >= l0, f_pee * base**nu_pee, 0.0)


def exponential_passive(stretch, ssm, cer):
    """Built-in *MAT_156 passive curve (SSP = 0) (docs/equations.md#mat156, LS-DYNA manual).

    stretch: lam_s [-], any shape; ssm: strain at which the passive stress reaches
    PIS [-] (> 0); cer: exponential constant [-].  With e = lam_s - 1:
    0 for e < 0; (exp(CER e / SSM) - 1) / (exp(CER) - 1) for CER != 0; e / SSM for CER = 0.
    exp(.) - 1 is evaluated with expm1, as in the C++ core, which keeps full
    relative accuracy at small strain (docs/decisions.md#mat156-constants).  Returns stress / PIS [-].
    """
    e = np.asarray(stretch, dtype=float) - 1.0
    if cer != 0.0:
        value = np.expm1(cer * e / ssm) / np.expm1(cer)
    else:
        value = e / ssm
    return np.where(e < 0.0, 0.0, value)


def _grid(start, stop, step, name):
    """Sample abscissae start + i * step, i = 0..N, N * step = stop - start (docs/decisions.md#default-curves, not accumulated)."""
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step = {step!r} is out of range: must be finite and > 0")
    count = int(round((stop - start) / step))
    if count < 1 or abs(count * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise ValueError(f"step = {step!r} is out of range: must divide the {name} range [{start}, {stop}] evenly")
    return start + np.arange(count + 1) * step


def default_force_length_table(step=0.001):
    """Default SVS table (docs/decisions.md#default-curves): Haeufle force-length at x = i * step over [0, 2.5], flat ends.

    Returns (x, y) float arrays: the samples x = i * step, i = 0..2500 (for
    step 0.001) with y = :func:`haeufle_force_length` (defaults), plus one
    extra grid point at each end, -step and 2.5 + step, repeating the end
    value (so the grid stays uniform and the curve extrapolates flat).
    """
    xs = _grid(0.0, 2.5, step, "force_length")
    ys = haeufle_force_length(xs)
    x = np.concatenate(([-step], xs, [xs[-1] + step]))
    y = np.concatenate(([ys[0]], ys, [ys[-1]]))
    return x, y


def default_force_velocity_table(step=0.001):
    """Default SVR table (docs/decisions.md#default-curves): Haeufle force-velocity at x = -1 + i * step over [-1, 2], flat ends.

    Returns (x, y): samples of :func:`haeufle_force_velocity` (defaults), plus
    the extra points (-1 - step, 0) and (2 + step, y(2)).
    """
    xs = _grid(-1.0, 2.0, step, "force_velocity")
    ys = haeufle_force_velocity(xs)
    x = np.concatenate(([-1.0 - step], xs, [xs[-1] + step]))
    y = np.concatenate(([ys[0]], ys, [ys[-1]]))
    return x, y


def default_passive_table(step=0.001):
    """Default SSP table (docs/decisions.md#default-curves): Haeufle passive at x = 0.9 + i * step over [0.9, 2.0].

    Returns (x, y): the point (0.9 - step, 0) followed by the samples of
    :func:`haeufle_passive` (defaults); below 0.9 the curve is 0, beyond 2.0
    it extrapolates linearly.
    """
    xs = _grid(0.9, 2.0, step, "passive")
    ys = haeufle_passive(xs)
    return np.concatenate(([0.9 - step], xs)), np.concatenate(([0.0], ys))


def default_material(pis=1e6, srm=5.0, dmp=0.0, rate_form="r17", step=0.001):
    """A *MAT_156 material object for :func:`mat156_stress` with the docs/decisions.md#default-curves default tables.

    pis: peak isometric stress [Pa] (paper: 1e6); srm: maximum strain rate [1/s]
    (paper: 5 arm, 2.2 torso/neck); dmp: damping [Pa s] (0 here: this helper adds
    no damping unless asked); SFR is the constant 1 (docs/decisions.md#mat156-constants).
    Returns a SimpleNamespace(pis, srm, dmp, rate_form, svs, svr, sfr, passive="curve", ssp).
    """

    def table(xy):
        return SimpleNamespace(x=xy[0], y=xy[1])

    return SimpleNamespace(
        pis=pis,
        srm=srm,
        dmp=dmp,
        rate_form=rate_form,
        svs=table(default_force_length_table(step)),
        svr=table(default_force_velocity_table(step)),
        sfr=flat_curve(1.0),
        passive="curve",
        ssp=table(default_passive_table(step)),
    )


def _material_fields(material):
    """Validate a material object and return its fields as plain values/arrays (docs/equations.md#mat156, docs/decisions.md#mat156-constants, #input-checks).

    Required attributes: pis, srm, dmp, svs, svr, sfr.  Optional: rate_form
    (default "r17"); passive ("curve" | "exponential"; if absent, "exponential"
    when the object has a non-None ssm, else "curve"); ssp (curve, or number c
    meaning the constant c) when passive == "curve"; ssm, cer (cer default 0)
    when passive == "exponential".
    """
    missing = [k for k in ("pis", "srm", "dmp", "svs", "svr", "sfr") if not hasattr(material, k)]
    if missing:
        raise ValueError(f"material: missing attribute(s) {', '.join(missing)}")
    pis, srm, dmp = float(material.pis), float(material.srm), float(material.dmp)
    _check_positive("pis", pis, indexed=False)
    _check_positive("srm", srm, indexed=False)
    _check_nonnegative("dmp", dmp, indexed=False)
    rate_form = getattr(material, "rate_form", "r17")
    _check_choice("rate_form", rate_form, _RATE_FORMS)
    passive = getattr(material, "passive", None)
    if passive is None:
        passive = "exponential" if getattr(material, "ssm", None) is not None else "curve"
    _check_choice("passive", passive, _PASSIVE_FORMS)
    svs = _curve_of(material.svs, "svs")
    svr = _curve_of(material.svr, "svr")
    sfr = _curve_of(material.sfr, "sfr")
    if not np.all(sfr[1] > 0):
        i = int(np.flatnonzero(~(sfr[1] > 0))[0])
        raise ValueError(f"sfr.y[{i}] = {sfr[1][i]!r} is out of range: must be > 0")
    fields = dict(pis=pis, srm=srm, dmp=dmp, rate_form=rate_form, passive=passive, svs=svs, svr=svr, sfr=sfr)
    if passive == "curve":
        fields["ssp"] = _curve_of(getattr(material, "ssp", None), "ssp")
    else:
        ssm = float(material.ssm)
        _check_positive("ssm", ssm, indexed=False)
        cer = float(getattr(material, "cer", 0.0) or 0.0)
        _check_finite("cer", cer, indexed=False)
        fields["ssm"], fields["cer"] = ssm, cer
    return fields


def _mat156_single(activation, stretch, strain_rate, f):
    """docs/equations.md#mat156 stress for one validated material (fields dict f); inputs broadcast."""
    a = np.asarray(activation, dtype=float)
    lam = np.asarray(stretch, dtype=float)
    eps_dot = np.asarray(strain_rate, dtype=float)
    sfr = curve_value(*f["sfr"], lam)
    if f["rate_form"] == "r17":
        rate_n = lam * eps_dot / (sfr * f["srm"])
        damping = f["dmp"] * lam * eps_dot
    else:
        rate_n = eps_dot / (sfr * f["srm"])
        damping = f["dmp"] * eps_dot
    if f["passive"] == "curve":
        ssp = curve_value(*f["ssp"], lam)
    else:
        ssp = exponential_passive(lam, f["ssm"], f["cer"])
    contractile = f["pis"] * a * curve_value(*f["svs"], lam) * curve_value(*f["svr"], rate_n)
    return contractile + f["pis"] * ssp + damping


def mat156_stress(activation, stretch, strain_rate, material):
    """*MAT_MUSCLE (*MAT_156) Hill stress (docs/equations.md#mat156, LS-DYNA manual R17).

    activation: a [-]; stretch: lam_s = l / l_opt [-]; strain_rate: eps_dot = v / l_opt [1/s];
    all broadcast to a common shape.
    material: an object with attributes pis [Pa], srm [1/s], dmp [Pa s],
    rate_form ("r17" | "engineering"), svs, svr, sfr (objects with .x/.y; docs/decisions.md#mat156-constants: a
    constant arrives as a flat two-point curve; a plain number c is accepted as
    the constant c), passive ("curve" | "exponential"), ssp (curve, when
    passive == "curve") or ssm, cer (when passive == "exponential").
    Or a sequence of such objects, one per element of the (1-D) broadcast inputs.

        rate_n = lam_s eps_dot / (SFR(lam_s) SRM)          ("engineering": eps_dot / (SFR SRM))
        sigma  = PIS a SVS(lam_s) SVR(rate_n) + PIS SSP(lam_s) + DMP lam_s eps_dot
                                                            ("engineering": DMP eps_dot)
    Returns sigma [Pa] (tension positive) of the broadcast shape.
    """
    if isinstance(material, (list, tuple)):
        a, lam, eps = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (activation, stretch, strain_rate)))
        if a.ndim != 1 or a.size != len(material):
            raise ValueError(
                f"material: a list of {len(material)} materials needs 1-D inputs of that length, got shape {a.shape}"
            )
        out = np.empty(a.shape)
        for i, mat in enumerate(material):
            out[i] = _mat156_single(a[i], lam[i], eps[i], _material_fields(mat))
        return out
    return _mat156_single(activation, stretch, strain_rate, _material_fields(material))


# ----------------------------------------------------------------------------
# docs/equations.md#delay-line + docs/decisions.md#delay-memory: neural delay line
# ----------------------------------------------------------------------------
class DelayLine:
    """Bounded-memory delay line for n channels on a uniform grid (docs/equations.md#delay-line, decisions docs/decisions.md#delay-memory).

    delay: per-channel delay delta [s], (n,) (a scalar means n = 1); 0 means no
    delay (the channel passes the current value through).  slots: K >= 1, the
    number of grid intervals over the delay; K + 1 grid values are kept per
    channel (ring slot j mod (K + 1)).

    Grid position of time t: ``P(t) = (t - t0) * K / delta`` (t0: first record);
    grid j holds x(t0 + j delta / K).

    Storage: one (K + 1, n) array, slot-major, so that channels with equal
    delays read and write neighbouring memory; every operation is over all
    channels at once (integer index arithmetic on arrays, masks for the few
    channels that gained grid points).
    """

    def __init__(self, delay, slots=32):
        delay = np.asarray(delay, dtype=float)
        if delay.ndim > 1:
            raise ValueError(f"delay: must be a scalar or 1-D array, got shape {delay.shape}")
        indexed = delay.ndim == 1
        delay = np.atleast_1d(delay)
        _check_nonnegative("delay", delay, indexed)
        if isinstance(slots, bool) or int(slots) != slots or slots < 1:
            raise ValueError(f"slots = {slots!r} is out of range: must be an integer >= 1")
        self.delay = delay.copy()
        self.slots = int(slots)
        self.n_channels = delay.size
        self._grid = np.zeros((self.slots + 1, self.n_channels))
        self._grid_flat = self._grid.reshape(-1)  # a view: flat indices for the reads
        self._delayed = np.flatnonzero(self.delay != 0.0)  # channels with delta > 0
        self._delayed_delay = self.delay[self._delayed]
        self._warm = False  # every channel past t0 + delta
        self._t0 = None
        self._t_prev = None
        self._x0 = None
        self._x_prev = None

    @property
    def t0(self):
        """Time of the first record [s], or None before it."""
        return self._t0

    def _positions(self, t):
        """P(t) = (t - t0) * K / delta of the delayed channels, (n_delayed,) (docs/decisions.md#delay-memory)."""
        return (t - self._t0) * self.slots / self._delayed_delay

    def _check_x(self, x):
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_channels,):
            raise ValueError(f"x: expected shape ({self.n_channels},), got {x.shape}")
        _check_finite("x", x)
        return x

    def record(self, t, x):
        """Record the sample (t, x): t [s] finite and strictly increasing; x (n,) finite.

        First call (t0, x0): every slot holds x0 (docs/decisions.md#delay-memory).  Later calls: for every
        integer j with floor(P(t_prev)) < j <= floor(P(t)) (only the newest
        K + 1), grid j gets ``x_prev + (j - P(t_prev)) / (P(t) - P(t_prev)) * (x - x_prev)``.
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t = {t!r} is out of range: must be finite")
        x = self._check_x(x)
        if self._t0 is not None and not t > self._t_prev:
            raise ValueError(f"t = {t!r} is out of range: must be > the previous time {self._t_prev!r}")
        self._record(t, x)

    def _record(self, t, x):
        """record() after its checks.  P(t_prev) and floor(P(t_prev)) are kept from the
        previous record; the new grid indices of channel c are j_first[c] + r for
        r = 0 .. count[c] - 1, written through a mask."""
        rows = self._delayed
        size = self.slots + 1
        if self._t0 is None:
            self._t0 = t
            self._x0 = x.copy()
            self._grid[:] = x[None, :]
            self._p = np.zeros(rows.size)
            self._j = np.zeros(rows.size, dtype=np.int64)
            self._slots_read(self._j)
        elif rows.size:
            p_prev, j_prev = self._p, self._j
            p = self._positions(t)
            j_last = np.floor(p).astype(np.int64)
            if (j_last > j_prev).any():
                j_first = np.maximum(j_prev + 1, j_last - self.slots)
                count = j_last - j_first + 1  # new grid points per channel, 0 .. K + 1
                offsets = np.arange(int(count.max()))
                take = offsets < count[:, None]  # (n_delayed, most)
                j = (j_first[:, None] + offsets)[take]
                owner = np.broadcast_to(np.arange(rows.size)[:, None], take.shape)[take]
                x_prev, x_now = self._x_prev[rows][owner], x[rows][owner]
                p_prev_o, p_o = p_prev[owner], p[owner]
                self._grid[j % size, rows[owner]] = x_prev + (j - p_prev_o) / (p_o - p_prev_o) * (x_now - x_prev)
                self._slots_read(j_last)
            self._p, self._j = p, j_last
        self._t_prev = t
        self._x_prev = x.copy()

    def _slots_read(self, newest):
        """Flat indices into the grid of grid points newest - K and newest - K + 1 of every
        delayed channel (slots (newest + 1) mod (K + 1) and (newest + 2) mod (K + 1))."""
        size = self.slots + 1
        self._read_low = (newest + 1) % size * self.n_channels + self._delayed
        self._read_high = (newest + 2) % size * self.n_channels + self._delayed

    def read(self, t):
        """Delayed values x(t - delta), (n,), read right after the record at t (docs/equations.md#delay-line, docs/decisions.md#delay-memory).

        t must be the time of the most recent record (the docs/equations.md#step step order).
        Per channel: p = P(t) - K; if p <= 0 the result is x(t0); otherwise with
        jd = floor(P(t)) - K and f = P(t) - floor(P(t)) it is
        ``g[jd] + f * (g[jd + 1] - g[jd])``.  delta = 0 returns the current value.
        """
        if self._t0 is None:
            raise ValueError("read: no sample recorded yet")
        t = float(t)
        if t != self._t_prev:
            raise ValueError(
                f"t = {t!r} is not valid: read must be called at the time of the last record ({self._t_prev!r})"
            )
        return self._read()

    def _read(self):
        """read() at the time of the last record, from its P(t) and floor(P(t))."""
        rows = self._delayed
        if not rows.size:
            return self._x_prev.copy()
        position = self._p
        f = position - self._j
        g0 = self._grid_flat.take(self._read_low)
        g1 = self._grid_flat.take(self._read_high)
        value = g0 + f * (g1 - g0)
        if not self._warm:  # P(t) <= K: t - delta <= t0, x(t0)
            early = position - self.slots <= 0.0
            self._warm = not early.any()
            value = np.where(early, self._x0[rows], value)
        if rows.size == self.n_channels:
            return value
        out = self._x_prev.copy()  # delta = 0: the current value
        out[rows] = value
        return out


# ----------------------------------------------------------------------------
# docs/equations.md#hybrid-control + 7: hybrid equilibrium-point controller
# ----------------------------------------------------------------------------
@dataclass
class StepResult:
    """Outputs of one :meth:`Controller.step` (docs/equations.md#step), each an (n,) float array.

    stimulation: u_k [-]; calcium: gamma_k [-]; activation: a_k [-];
    stress: sigma_k [Pa]; force: F_k = area * sigma_k [N].
    """

    stimulation: np.ndarray
    calcium: np.ndarray
    activation: np.ndarray
    stress: np.ndarray
    force: np.ndarray


def _is_curve(obj):
    return hasattr(obj, "x") and hasattr(obj, "y")


class Controller:
    """Hybrid EP controller + Hatze activation + *MAT_156 force for n muscles (docs/equations.md#hybrid-control, #step; docs/decisions.md#first-call, #feedback-gate, #input-checks).

    l_opt: optimal length [m], scalar or (n,); area: cross-section (PCSA) [m^2];
    material: one material object (see :func:`mat156_stress`) or a list of n;
    hatze: one Hatze params object (m, rho_c, l_rho, nu, a_min) or a list of n;
    None -> the paper set (m = 10 1/s, rho_c = 9.10, l_rho = 2.9, nu = 2, a_min = 0.005);
    kp [-], kd [s], delay [s]: scalars or (n,) (defaults 3, 0.1 s, 25 ms);
    delay_slots: K (one value for all muscles); mode: "paper" | "ehtm";
    integrator: "exact" | "euler"; calcium_init: gamma_0, scalar or (n,) in [0, 1],
    or "steady" (gamma_0 = u_0).
    n is the common length of the array/list arguments (1 if all are scalars).

    Schedules (per muscle, constant or piecewise-linear curve of time, docs/equations.md#hybrid-control):
    target length (default: l_opt), open-loop stimulation (default 0) and the
    feedback switch-on time (default -inf, always on; docs/decisions.md#feedback-gate).
    """

    def __init__(
        self,
        l_opt,
        area,
        material,
        hatze=None,
        kp=3.0,
        kd=0.1,
        delay=0.025,
        delay_slots=32,
        mode="paper",
        integrator="exact",
        calcium_init=0.0,
    ):
        _check_choice("mode", mode, _MODES)
        _check_choice("integrator", integrator, _INTEGRATORS)
        steady = isinstance(calcium_init, str)
        if steady and calcium_init != "steady":
            raise ValueError(
                f"calcium_init = {calcium_init!r} is not valid: must be a number in [0, 1], an array or 'steady'"
            )

        arrays = dict(l_opt=l_opt, area=area, kp=kp, kd=kd, delay=delay)
        if not steady:
            arrays["calcium_init"] = calcium_init
        sizes = {}
        for name, value in arrays.items():
            nd = np.ndim(value)
            if nd > 1:
                raise ValueError(f"{name}: must be a scalar or 1-D array, got shape {np.shape(value)}")
            if nd == 1:
                sizes[name] = len(value)
        for name, value in (("material", material), ("hatze", hatze)):
            if isinstance(value, (list, tuple)):
                sizes[name] = len(value)
        distinct = set(sizes.values())
        if len(distinct) > 1:
            raise ValueError("inconsistent number of muscles: " + ", ".join(f"{k} has {v}" for k, v in sizes.items()))
        n = distinct.pop() if distinct else 1
        if n < 1:
            raise ValueError("l_opt: needs at least one muscle")
        self.n_muscles = n

        def per_muscle(value):
            return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

        self.l_opt = per_muscle(l_opt)
        self.area = per_muscle(area)
        self.kp = per_muscle(kp)
        self.kd = per_muscle(kd)
        self.delay = per_muscle(delay)
        _check_positive("l_opt", self.l_opt)
        _check_positive("area", self.area)
        _check_nonnegative("kp", self.kp)
        _check_nonnegative("kd", self.kd)
        _check_nonnegative("delay", self.delay)
        if isinstance(delay_slots, bool) or int(delay_slots) != delay_slots or delay_slots < 1:
            raise ValueError(f"delay_slots = {delay_slots!r} is out of range: must be an integer >= 1")
        self.delay_slots = int(delay_slots)
        self.mode = mode
        self.integrator = integrator

        # materials: validated once per distinct object, then turned into
        # per-muscle arrays and groups of muscles sharing a curve
        self._compile_materials(material)

        # Hatze parameters as (n,) arrays
        if hatze is None:
            hatze = hatze_preset("paper")
        params = hatze if isinstance(hatze, (list, tuple)) else [hatze] * n
        self.hatze = SimpleNamespace(
            **{
                key: np.array([float(getattr(p, key)) for p in params])
                for key in ("m", "rho_c", "l_rho", "nu", "a_min")
            }
        )
        h = self.hatze
        _check_positive("m", h.m)
        _check_positive("rho_c", h.rho_c)
        _fail_first("l_rho", h.l_rho, np.isfinite(h.l_rho) & (h.l_rho > 1), "must be finite and > 1", True)
        _check_positive("nu", h.nu)
        _fail_first(
            "a_min", h.a_min, np.isfinite(h.a_min) & (h.a_min >= 0) & (h.a_min < 1), "must satisfy 0 <= a_min < 1", True
        )
        # sub-expressions of calcium_step and hatze_rho that do not change during a run
        self._minus_m = -h.m
        self._l_rel_high = h.l_rho - L_REL_GUARD
        self._rho_scale = h.rho_c * (h.l_rho - 1.0)

        self._steady = steady
        if steady:
            self._calcium_init = None
        else:
            self._calcium_init = per_muscle(calcium_init)
            ci = self._calcium_init
            _fail_first("calcium_init", ci, np.isfinite(ci) & (ci >= 0) & (ci <= 1), "must be in [0, 1]", True)

        self._target = self._schedule("target_length", self.l_opt, positive=True)  # default: l_opt
        self._open_loop = self._schedule("open_loop", 0.0, positive=False)
        self._feedback_on = np.full(n, -np.inf)
        self._always_on = True

        # one delay line for both signals: channels 0..n-1 length, n..2n-1 velocity
        self._delay_line = DelayLine(np.concatenate([self.delay, self.delay]), self.delay_slots)
        self._t_prev = None
        self._stimulation = np.zeros(n)
        self._calcium = np.zeros(n)

    def _compile_materials(self, material):
        """Per-muscle arrays of the *MAT_156 scalars and, per curve field, the groups of
        muscles that share one curve (the same curve object, or the same constant)."""
        n = self.n_muscles
        objects = list(material) if isinstance(material, (list, tuple)) else [material] * n
        self._material_objects = objects  # keeps the ids below valid
        fields_of = {}
        fields = []
        for mat in objects:
            if id(mat) not in fields_of:
                fields_of[id(mat)] = _material_fields(mat)
            fields.append(fields_of[id(mat)])
        self._pis = np.array([f["pis"] for f in fields])
        self._srm = np.array([f["srm"] for f in fields])
        self._dmp = np.array([f["dmp"] for f in fields])
        r17 = np.array([f["rate_form"] == "r17" for f in fields])
        self._rate_r17 = True if r17.all() else False if not r17.any() else r17
        exponential = np.array([f["passive"] == "exponential" for f in fields])
        self._exponential = np.flatnonzero(exponential)
        self._ssm = np.array([f.get("ssm", 1.0) for f in fields])[self._exponential]
        self._cer = np.array([f.get("cer", 0.0) for f in fields])[self._exponential]
        self._curve_groups = {}
        # Curve objects are grouped by identity; an attribute may hand out a fresh
        # wrapper each time (ephc.Mat156), so every object looked at is kept alive
        # until the grouping is done, else a freed wrapper's id could be reused.
        alive = []
        for name in ("svs", "svr", "sfr", "ssp"):
            groups = {}
            for i, (mat, f) in enumerate(zip(objects, fields)):
                if name == "ssp" and exponential[i]:
                    continue
                obj = getattr(mat, name)
                alive.append(obj)
                key = ("curve", id(obj)) if _is_curve(obj) else ("constant", float(obj))
                if key not in groups:
                    groups[key] = ([], _Table(*f[name]))
                groups[key][0].append(i)
            self._curve_groups[name] = [
                (None if len(members) == n else np.array(members), table) for members, table in groups.values()
            ]

    def _curve_values(self, name, q):
        """Values of curve field ``name`` of every muscle at q (n,); 0 where a muscle has none."""
        groups = self._curve_groups[name]
        if len(groups) == 1 and groups[0][0] is None:
            return groups[0][1].value(q)
        out = np.zeros(self.n_muscles)
        for members, table in groups:
            out[members] = table.value(q[members])
        return out

    # --- schedules -----------------------------------------------------------
    def _schedule(self, name, value, positive):
        """Check a schedule and compile it: SimpleNamespace(constant=(n,) values, 0 where a
        curve applies; curves=[(muscle indices, _Table)] one per shared curve object)."""
        n = self.n_muscles
        if _is_curve(value):
            items = [value] * n
        elif isinstance(value, (list, tuple)) or np.ndim(value) == 1:
            if len(value) != n:
                raise ValueError(f"{name}: expected {n} entries, got {len(value)}")
            items = list(value)
        elif np.ndim(value) == 0:
            items = [value] * n
        else:
            raise ValueError(
                f"{name}: must be a number, an ({n},) array, a curve or a list of {n}, got shape {np.shape(value)}"
            )
        rule = "must be finite and > 0" if positive else "must be finite"
        constant = np.zeros(n)
        curves = {}
        for i, item in enumerate(items):
            if _is_curve(item):
                if id(item) not in curves:
                    x, y = _as_curve_arrays(item.x, item.y, f"{name}[{i}]")
                    ok = np.isfinite(y) & (y > 0) if positive else np.isfinite(y)
                    _fail_first(f"{name}[{i}].y", y, ok, rule, True)
                    curves[id(item)] = ([], _Table(x, y))
                curves[id(item)][0].append(i)
            else:
                v = float(item)
                ok = math.isfinite(v) and (v > 0 or not positive)
                if not ok:
                    raise ValueError(f"{name}[{i}] = {v!r} is out of range: {rule}")
                constant[i] = v
        return SimpleNamespace(constant=constant, curves=[(np.array(m), table) for m, table in curves.values()])

    def set_target_length(self, value):
        """Target lengths lambda [m] (docs/equations.md#hybrid-control): a number, an (n,) array, a curve of time
        (object with .x [s] / .y [m]) for all muscles, or a list of n numbers/curves.
        Finite and > 0 (docs/decisions.md#input-checks).  Default before the first call: l_opt."""
        self._target = self._schedule("target_length", value, positive=True)

    def set_open_loop(self, value):
        """Open-loop stimulation u_open [-] (docs/equations.md#hybrid-control), same forms as :meth:`set_target_length`;
        finite (the sum is clamped to [0, 1]).  Default 0."""
        self._open_loop = self._schedule("open_loop", value, positive=False)

    def set_feedback_on(self, times):
        """Per-muscle feedback switch-on time [s], scalar or (n,) (docs/decisions.md#feedback-gate): the closed-loop
        term is active while t >= feedback_on.  Default -inf (always on); +inf = never."""
        if np.ndim(times) > 1 or (np.ndim(times) == 1 and len(times) != self.n_muscles):
            raise ValueError(f"feedback_on: expected a scalar or shape ({self.n_muscles},), got {np.shape(times)}")
        values = np.broadcast_to(np.asarray(times, dtype=float), (self.n_muscles,)).copy()
        _fail_first("feedback_on", values, ~np.isnan(values), "must not be NaN", np.ndim(times) == 1)
        self._feedback_on = values
        self._always_on = bool(np.all(values == -np.inf))  # the gate t >= feedback_on never closes

    @staticmethod
    def _evaluate(schedule, t, slope=True):
        """Values and time slopes of a compiled schedule at t: (n,), (n,); slope 0 for constants (docs/decisions.md#feedback-gate);
        the slopes are None if not asked for.

        Every muscle of a shared curve gets the same value: one look-up per curve."""
        if not schedule.curves:
            return schedule.constant, (np.zeros(schedule.constant.size) if slope else None)
        value = schedule.constant.copy()
        slopes = np.zeros(value.size) if slope else None
        for members, table in schedule.curves:
            i = table.segment(t)
            value[members] = table.y[i] + table.slope[i] * (t - table.x[i])
            if slope:
                slopes[members] = table.slope[i]
        return value, slopes

    # --- state ---------------------------------------------------------------
    @property
    def stimulation(self):
        """u of the last step (n,) [-] (held over the next step)."""
        return self._stimulation.copy()

    @property
    def calcium(self):
        """gamma of the last step (n,) [-]."""
        return self._calcium.copy()

    @property
    def time(self):
        """Time of the last step [s], None before the first."""
        return self._t_prev

    # --- the step ------------------------------------------------------------
    def _stimulation_law(self, t, l_d, v_d):
        """u_k from docs/equations.md#hybrid-control with the gate and ehtm rules of docs/decisions.md#feedback-gate."""
        paper = self.mode == "paper"
        target, target_rate = self._evaluate(self._target, t, slope=not paper)
        u_open, _ = self._evaluate(self._open_loop, t, slope=False)
        gate = True if self._always_on else t >= self._feedback_on
        if paper:
            u_closed = _clip(self.kp * (l_d - target) / self.l_opt + self.kd * v_d / self.l_opt, 0.0, 1.0)
            if gate is not True:
                u_closed = np.where(gate, u_closed, 0.0)
        else:
            pd = (self.kp * (l_d - target) + self.kd * (v_d - target_rate)) / self.l_opt
            u_closed = np.where(gate & (l_d > target), pd, 0.0)
        return _clip(u_closed + u_open, 0.0, 1.0)

    def _stress(self, activation, stretch, strain_rate):
        """docs/equations.md#mat156 stress (n,) [Pa] of every muscle: the arithmetic of :func:`mat156_stress`
        with per-muscle arrays, one curve look-up per group of muscles sharing a curve."""
        lam, eps_dot = stretch, strain_rate
        sfr = self._curve_values("sfr", lam)
        r17 = self._rate_r17
        if r17 is True:
            rate_n = lam * eps_dot / (sfr * self._srm)
            damping = self._dmp * lam * eps_dot
        elif r17 is False:
            rate_n = eps_dot / (sfr * self._srm)
            damping = self._dmp * eps_dot
        else:
            rate_n = np.where(r17, lam * eps_dot, eps_dot) / (sfr * self._srm)
            damping = np.where(r17, self._dmp * lam * eps_dot, self._dmp * eps_dot)
        ssp = self._curve_values("ssp", lam)
        if self._exponential.size:
            e = lam[self._exponential] - 1.0
            cer, ssm, curved = self._cer, self._ssm, self._cer != 0.0
            value = e / ssm  # CER = 0: linear
            if curved.any():
                value[curved] = np.expm1(cer[curved] * e[curved] / ssm[curved]) / np.expm1(cer[curved])
            ssp[self._exponential] = np.where(e < 0.0, 0.0, value)
        contractile = self._pis * activation * self._curve_values("svs", lam) * self._curve_values("svr", rate_n)
        return contractile + self._pis * ssp + damping

    def set_state(self, state):
        """Load a run state saved by the C++ core (``ephc.Controller.get_state``, ``ephc_save_state``).

        state: bytes in the layout of docs/c_abi.md "State format", read here
        from that description alone (native byte order). Lets a reference run
        continue a core run from any step, e.g. the last steps of a run too
        long for NumPy. Checks the magic, the layout version, the size, n, K,
        mode and integrator (ValueError naming what differs); the parameter
        fingerprints are not checked (the caller builds the same model).
        """
        words = np.frombuffer(bytes(state), dtype=np.uint64)
        n, slots = self.n_muscles, self.delay_slots
        ring = slots + 1
        fields = 21
        if len(state) < 64 or bytes(state[:8]) != b"EPHCSTAT" or int(words[1]) & 0xFFFFFFFF != 1:
            raise ValueError("state: not an ephc state of layout version 1")
        expected = 8 * (8 + fields + n + 4 + n * (5 + 2 * ring) + 1)
        header = [int(w) for w in words[2:8]]
        if (
            header[:3] != [expected, n, slots]
            or header[3] != _MODES.index(self.mode)
            or header[4] != _INTEGRATORS.index(self.integrator)
            or len(state) != expected
        ):
            raise ValueError(
                f"state: saved by another controller (bytes, n, K, mode, integrator = {header[:5]}, "
                f"this one needs {[expected, n, slots, _MODES.index(self.mode), _INTEGRATORS.index(self.integrator)]})"
            )
        floats = words.view(np.float64)
        run = 8 + fields + n
        t0, t_last = float(floats[run]), float(floats[run + 1])
        initialized = int(words[run + 2])
        calcium = floats[run + 4 : run + 4 + n].copy()
        stimulation = floats[run + 4 + n : run + 4 + 2 * n].copy()
        newest = words[run + 4 + 2 * n : run + 4 + 3 * n].astype(np.int64)
        last = floats[run + 4 + 3 * n : run + 4 + 5 * n].reshape(n, 2)
        grid = floats[run + 4 + 5 * n : run + 4 + 5 * n + 2 * n * ring].reshape(n, 2, ring)  # oldest first
        line = self._delay_line
        if not initialized:
            line._t0 = line._t_prev = None
            self._t_prev = None
            return
        # The saved values are ring slots newest + 1, ..., newest + K + 1 (mod K + 1), i.e. grid
        # points newest - K .. newest; this reference keeps grid j in row j mod (K + 1) (docs/decisions.md#delay-memory).
        rows = (newest[:, None] + 1 + np.arange(ring)[None, :]) % ring  # (n, K + 1)
        for signal in range(2):
            line._grid[rows, np.arange(n)[:, None] + signal * n] = grid[:, signal, :]
        line._t0, line._t_prev = t0, t_last
        line._x_prev = np.concatenate([last[:, 0], last[:, 1]])
        line._x0 = line._grid[0].copy()  # slot 0 holds x(t0) until grid K + 1 is written
        delayed = line._delayed
        line._p = line._positions(t_last)
        line._j = np.concatenate([newest, newest])[delayed]
        line._warm = bool(np.all(line._p - slots > 0.0))
        line._slots_read(line._j)
        self._t_prev = t_last
        self._calcium = calcium
        self._stimulation = stimulation

    def step(self, t, length, velocity):
        """Advance to time t and return the outputs at t (docs/equations.md#step; docs/decisions.md#first-call for the first call).

        t: time [s], finite, strictly increasing; length: l [m] (n,), finite and > 0;
        velocity: v = dl/dt [m/s] (n,), lengthening positive, finite.
        Call k >= 1: (1) gamma integrated over [t_{k-1}, t_k] with u_{k-1} held;
        (2) delay record (t, l, v) and read l_d, v_d at t - delta; (3) schedules;
        (4) u_k (docs/equations.md#hybrid-control); (5) a_k = Hatze(gamma_k, l / l_opt); (6) stress and force.
        Call 0: no integration; l_d = l_0, v_d = v_0; gamma_0 = calcium_init or u_0 ("steady").
        A rejected call (ValueError) leaves the state untouched.
        """
        n = self.n_muscles
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t = {t!r} is out of range: must be finite")
        if self._t_prev is not None and not t > self._t_prev:
            raise ValueError(f"t = {t!r} is out of range: must be > the previous time {self._t_prev!r}")
        length = np.asarray(length, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        if length.shape != (n,):
            raise ValueError(f"length: expected shape ({n},), got {length.shape}")
        if velocity.shape != (n,):
            raise ValueError(f"velocity: expected shape ({n},), got {velocity.shape}")
        if not (np.isfinite(length) & (length > 0)).all():
            _check_positive("length", length)
        if not np.isfinite(velocity).all():
            _check_finite("velocity", velocity)

        # Everything below is whole-array NumPy over the n muscles, with the
        # operations of calcium_step, hatze_activation and mat156_stress in the
        # same order (constant sub-expressions cached at construction).
        first = self._t_prev is None
        h = self.hatze
        if not first:
            dt = t - self._t_prev
            u, gamma = self._stimulation, self._calcium
            if self.integrator == "exact":
                calcium = u + (gamma - u) * np.exp(self._minus_m * dt)
            else:
                calcium = gamma + dt * h.m * (u - gamma)
            calcium = _clip(calcium, 0.0, 1.0)
        self._delay_line._record(t, np.concatenate([length, velocity]))  # inputs checked above
        delayed = self._delay_line._read()
        l_d, v_d = delayed[:n], delayed[n:]
        stimulation = self._stimulation_law(t, l_d, v_d)
        if first:
            calcium = stimulation.copy() if self._steady else self._calcium_init.copy()
        stretch = length / self.l_opt
        l_rel = _clip(stretch, L_REL_GUARD, self._l_rel_high)  # hatze_rho (docs/decisions.md#hatze-guards)
        power = (self._rho_scale / (h.l_rho / l_rel - 1.0) * calcium) ** h.nu
        activation = (h.a_min + power) / (1.0 + power)
        stress = self._stress(activation, stretch, velocity / self.l_opt)
        force = self.area * stress

        self._t_prev = t
        self._stimulation = stimulation
        self._calcium = calcium
        return StepResult(
            stimulation=stimulation.copy(), calcium=calcium.copy(), activation=activation, stress=stress, force=force
        )
