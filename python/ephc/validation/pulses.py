"""Vehicle pulse shapes for the occupant scenarios (docs/scoring.md "Pulses").

Every pulse is the **vehicle's** translational acceleration a(t) [m/s^2] in the
vehicle frame: x forward, y left, z up. A braking vehicle has a(t) along -x;
the occupant, described in the vehicle frame, feels the inertial load -m a(t),
i.e. forward (+x). This is the convention of
:meth:`ephc.multibody.Model.set_base_acceleration` ("every body feels the
fictitious force -m a(t)"), so ``model.set_base_acceleration(*pulse.curves())``
applies a pulse as it is.

Shapes (sources: OM4IS, Kirschbichler et al. 2014, IRCOBI, as summarised in
docs/data.md#published-plausibility-ranges and the paper: emergency braking 50 km/h to 0 with a
peak of 10 m/s^2; lane change at 50 km/h with a peak lateral acceleration of
10 m/s^2 to both sides). The OM4IS time histories are not public; the ramp
durations and the lane offset below are **assumptions** (labelled A1-A4 in
docs/scoring.md) chosen to give those peaks and speeds:

- :func:`braking`: raised-cosine ramp up over ``rise_time`` (A1: 0.3 s), a
  plateau at ``peak``, raised-cosine ramp down over ``release_time`` (A2:
  0.1 s) when the car stops; the plateau length is set so that the area
  equals ``v0`` (the car comes to rest).
- :func:`lane_change`: one full period of a sine (``shape="sine"``, default)
  or a pair of raised-cosine trapezoids of opposite sign
  (``shape="trapezoid"``); the duration is set by ``lane_offset`` (A3: 3.5 m,
  one lane) so the lateral velocity returns to 0 and the car ends displaced by
  the lane offset. ``sign_change_time`` is where the lateral acceleration
  changes sign (targets are reversed there, paper "Lane change").
- :func:`combined`: both at once (A4: the lateral profile is prescribed in
  time, not scaled with the falling speed).
- :func:`from_csv`: a user's own pulse, checked with :mod:`ephc.validation.signals`.

Pulses are sampled (default every 1 ms) with every breakpoint of the shape on
a sample, and the solver interpolates linearly between samples; the sampled
pulse is what the attributes describe (``velocity`` and ``displacement`` are
the exact integrals of the piecewise-linear acceleration).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence, Union

import numpy as np

from . import signals as _signals

__all__ = ["KMH", "Pulse", "braking", "combined", "from_csv", "lane_change"]

#: 1 km/h in m/s.
KMH = 1.0 / 3.6

#: Default speed of the OM4IS manoeuvres [m/s] (50 km/h).
SPEED_50_KMH = 50.0 * KMH


def _sign_change_time(time, lateral):
    """First time the lateral acceleration crosses zero after its first lobe, or nan.

    The first lobe's sign is that of ``lateral`` where |lateral| first reaches half its
    maximum; the crossing is the first later sample of the other sign or zero, linearly
    interpolated.
    """
    magnitude = np.abs(lateral)
    top = float(np.max(magnitude)) if lateral.size else 0.0
    if top == 0.0:
        return math.nan
    k0 = int(np.argmax(magnitude >= 0.5 * top))
    sign = math.copysign(1.0, lateral[k0])
    after = np.nonzero(sign * lateral[k0:] <= 0.0)[0]
    if after.size == 0:
        return math.nan
    k = k0 + int(after[0])
    s0, s1 = lateral[k - 1], lateral[k]
    if s1 == 0.0:
        return float(time[k])
    return float(time[k - 1] + s0 / (s0 - s1) * (time[k] - time[k - 1]))


@dataclass
class Pulse:
    """A vehicle pulse (n samples).

    time : (n,) [s], strictly increasing; acceleration : (n, 3) [m/s^2], the vehicle's
    acceleration in the vehicle frame (x forward, y left, z up; braking is -x).
    Linear between samples, held at the end values outside (as the solver uses it).

    Attributes (computed from the samples):
    peak [m/s^2] the largest |a| (Euclidean norm over x, y, z); peak_time [s] where it
    first occurs; t10 [s] the first time |a| reaches 10 % of ``peak`` (the paper switches
    the feedback on there); sign_change_time [s] where the lateral acceleration a_y
    changes sign after its first lobe (nan if it does not); lateral_peak_times [s] the
    times of the largest |a_y| of each lobe (empty without lateral acceleration);
    stop_time [s] (braking) where the braking ends, nan otherwise; name; parameters:
    the arguments that built it.
    """

    time: np.ndarray
    acceleration: np.ndarray
    name: str = "pulse"
    parameters: Dict[str, object] = field(default_factory=dict)
    stop_time: float = math.nan

    def __post_init__(self):
        self.time = np.asarray(self.time, dtype=float)
        self.acceleration = np.asarray(self.acceleration, dtype=float)
        n = self.time.size
        if self.time.ndim != 1 or n < 2:
            raise ValueError(f"pulse {self.name!r}: time must be 1-D with >= 2 samples, got shape {self.time.shape}")
        if self.acceleration.shape != (n, 3):
            raise ValueError(
                f"pulse {self.name!r}: acceleration must have shape (n, 3) = ({n}, 3), got {self.acceleration.shape}"
            )
        magnitude = np.linalg.norm(self.acceleration, axis=1)
        k = int(np.argmax(magnitude))
        self.peak = float(magnitude[k])
        self.peak_time = float(self.time[k])
        self.t10 = _signals.first_crossing(self.time, magnitude, 0.1 * self.peak) if self.peak > 0 else math.nan
        lateral = self.acceleration[:, 1]
        self.sign_change_time = _sign_change_time(self.time, lateral)
        peaks = []
        if np.any(lateral != 0.0):
            split = self.sign_change_time
            first = self.time <= split if math.isfinite(split) else np.ones(n, bool)
            for part in (first, ~first):
                if np.any(part) and np.any(lateral[part] != 0.0):
                    index = np.nonzero(part)[0]
                    peaks.append(float(self.time[index[int(np.argmax(np.abs(lateral[part])))]]))
        self.lateral_peak_times = peaks

    # ------------------------------------------------------------------ use
    def __call__(self, t):
        """Acceleration at times ``t`` (scalar or (m,)) [s]: (3,) or (m, 3) [m/s^2], linear, held outside."""
        t_arr = np.asarray(t, dtype=float)
        out = np.stack([np.interp(t_arr, self.time, self.acceleration[:, k]) for k in range(3)], axis=-1)
        return out

    def curves(self):
        """``(time (n,) [s], acceleration (n, 3) [m/s^2])``: the arguments of
        :meth:`ephc.multibody.Model.set_base_acceleration` (use ``model.set_base_acceleration(*pulse.curves())``)."""
        return self.time.copy(), self.acceleration.copy()

    def inertial_load(self):
        """(n, 3) [m/s^2]: the inertial load per unit mass on the occupant in the vehicle frame, -acceleration."""
        return -self.acceleration

    @property
    def velocity(self):
        """(n, 3) [m/s]: the vehicle's velocity change from time[0] (exact integral of the linear pieces)."""
        dt = np.diff(self.time)[:, None]
        steps = 0.5 * dt * (self.acceleration[1:] + self.acceleration[:-1])
        return np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])

    @property
    def displacement(self):
        """(n, 3) [m]: the vehicle's displacement from time[0] relative to its initial velocity (exact double
        integral of the linear pieces: x1 = x0 + v0 dt + dt^2 (2 a0 + a1) / 6)."""
        dt = np.diff(self.time)[:, None]
        v = self.velocity
        steps = v[:-1] * dt + dt**2 * (2.0 * self.acceleration[:-1] + self.acceleration[1:]) / 6.0
        return np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])

    @property
    def duration(self):
        """time[-1] - time[0] [s]."""
        return float(self.time[-1] - self.time[0])


# ------------------------------------------------------------------ helpers
def _positive(name, value, allow_zero=False):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}") from None
    ok = value >= 0 if allow_zero else value > 0
    if not (math.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} = {value!r} is out of range: must be finite and {bound}")
    return value


class _Piecewise:
    """Builds a sampled 1-D profile segment by segment; every segment end is a sample."""

    def __init__(self, dt):
        self.dt = dt
        self.times = [np.array([0.0])]
        self.values = [np.array([0.0])]
        self.t = 0.0

    def add(self, duration, shape, multiple=1):
        """Appends ``shape(s)`` for s in (0, 1] over ``duration`` [s] (nothing for duration 0); the number
        of intervals is a multiple of ``multiple`` (4 puts a sine's peaks and zero crossing on samples)."""
        if duration <= 0.0:
            return
        n = multiple * max(1, int(math.ceil(duration / (self.dt * multiple) - 1e-9)))
        s = np.arange(1, n + 1) / n
        self.times.append(self.t + s * duration)
        self.values.append(shape(s))
        self.t += duration

    def result(self):
        return np.concatenate(self.times), np.concatenate(self.values)


def _rise(level_from, level_to):
    """Raised-cosine ramp from level_from to level_to over s in [0, 1] (zero slope at both ends)."""
    return lambda s: level_from + (level_to - level_from) * 0.5 * (1.0 - np.cos(np.pi * s))


def _flat(level):
    return lambda s: np.full_like(s, level)


# ------------------------------------------------------------------ shapes
def braking(
    v0: float = SPEED_50_KMH,
    peak: float = 10.0,
    start_time: float = 0.1,
    rise_time: Optional[float] = 0.3,
    release_time: float = 0.1,
    jerk: Optional[float] = None,
    end_hold: float = 0.2,
    dt: float = 1.0e-3,
) -> Pulse:
    """Emergency braking from ``v0`` to rest (OM4IS: 50 km/h, peak 10 m/s^2).

    v0 : initial speed [m/s] > 0 (default 50 km/h = 13.89 m/s).
    peak : plateau deceleration [m/s^2] > 0 (the vehicle's a_x is -peak there).
    start_time : zero acceleration before the braking starts [s] >= 0.
    rise_time : duration of the raised-cosine ramp up [s] > 0 (assumption A1: 0.3 s);
        peak jerk = pi peak / (2 rise_time).
    jerk : alternative to rise_time: the peak jerk [m/s^3] > 0 (rise_time = pi peak / (2 jerk)).
    release_time : duration of the raised-cosine ramp down when the car stops [s] > 0 (A2: 0.1 s).
    end_hold : zero acceleration after the stop [s] >= 0; dt : sample spacing [s] > 0.

    The plateau lasts v0 / peak - (rise_time + release_time) / 2 so that the area of the
    deceleration equals v0 (exactly for the samples: the trapezoid sum of a full
    raised-cosine ramp whose ends are samples is its exact area). Raises ValueError if the
    ramps are too long for v0 (negative plateau).

    Returns a :class:`Pulse` with acceleration (n, 3) = (-decel, 0, 0) and ``stop_time`` the
    end of the ramp down.
    """
    v0 = _positive("v0", v0)
    peak = _positive("peak", peak)
    start_time = _positive("start_time", start_time, allow_zero=True)
    release_time = _positive("release_time", release_time)
    end_hold = _positive("end_hold", end_hold, allow_zero=True)
    dt = _positive("dt", dt)
    if jerk is not None:
        jerk = _positive("jerk", jerk)
        rise_time = math.pi * peak / (2.0 * jerk)
    rise_time = _positive("rise_time", rise_time)
    plateau = v0 / peak - 0.5 * (rise_time + release_time)
    if plateau < 0.0:
        raise ValueError(
            f"rise_time + release_time = {rise_time + release_time:g} s is out of range: must be "
            f"<= 2 v0 / peak = {2.0 * v0 / peak:g} s (the car would stop during the ramps)"
        )
    profile = _Piecewise(dt)
    profile.add(start_time, _flat(0.0))
    profile.add(rise_time, _rise(0.0, peak))
    profile.add(plateau, _flat(peak))
    profile.add(release_time, _rise(peak, 0.0))
    stop = profile.t
    profile.add(end_hold, _flat(0.0))
    t, decel = profile.result()
    acceleration = np.zeros((t.size, 3))
    acceleration[:, 0] = -decel
    return Pulse(
        t,
        acceleration,
        name="braking",
        stop_time=stop,
        parameters=dict(
            v0=v0,
            peak=peak,
            start_time=start_time,
            rise_time=rise_time,
            release_time=release_time,
            plateau=plateau,
            end_hold=end_hold,
            dt=dt,
        ),
    )


def _lane_change_profile(peak_lateral, lane_offset, shape, rise_time, start_time, end_hold, dt, first_sign):
    profile = _Piecewise(dt)
    profile.add(start_time, _flat(0.0))
    a = first_sign * peak_lateral
    if shape == "sine":
        # displacement of one sine period a sin(2 pi t / T): a T^2 / (2 pi)
        period = math.sqrt(2.0 * math.pi * lane_offset / peak_lateral)
        profile.add(period, lambda s: a * np.sin(2.0 * np.pi * s), multiple=4)
        sign_change = start_time + 0.5 * period
        extra = dict(period=period)
    elif shape == "trapezoid":
        # each lobe: ramp r, plateau p, ramp r; lobe area A (p + r), lobe length L = p + 2 r;
        # displacement of the pair A (p + r) L  ->  p^2 + 3 r p + 2 r^2 - d / A = 0
        r = rise_time
        plateau = 0.5 * (-3.0 * r + math.sqrt(r * r + 4.0 * lane_offset / peak_lateral))
        if plateau < 0.0:
            raise ValueError(
                f"rise_time = {r:g} s is out of range for shape 'trapezoid': must be <= "
                f"sqrt(lane_offset / (2 peak_lateral)) = {math.sqrt(lane_offset / (2 * peak_lateral)):g} s"
            )
        for level in (a, -a):
            profile.add(r, _rise(0.0, level))
            profile.add(plateau, _flat(level))
            profile.add(r, _rise(level, 0.0))
        sign_change = start_time + plateau + 2.0 * r
        extra = dict(plateau=plateau, rise_time=r)
    else:
        raise ValueError(f"shape = {shape!r} is not known: use 'sine' or 'trapezoid'")
    end = profile.t
    profile.add(end_hold, _flat(0.0))
    t, lateral = profile.result()
    return t, lateral, sign_change, end, extra


def lane_change(
    v: float = SPEED_50_KMH,
    peak_lateral: float = 10.0,
    lane_offset: float = 3.5,
    shape: str = "sine",
    direction: str = "left",
    rise_time: float = 0.15,
    start_time: float = 0.1,
    end_hold: float = 0.2,
    dt: float = 1.0e-3,
) -> Pulse:
    """Lane change at constant speed ``v`` (OM4IS: 50 km/h, lateral acceleration up to 10 m/s^2 both ways).

    v : forward speed [m/s] > 0 (recorded; the longitudinal acceleration is 0).
    peak_lateral : peak lateral acceleration [m/s^2] > 0 (reached to both sides).
    lane_offset : lateral displacement of the car at the end [m] > 0 (assumption A3: 3.5 m).
    shape : "sine" (one full period A sin(2 pi t / T), T = sqrt(2 pi d / A): 1.48 s for the
        defaults) or "trapezoid" (two raised-cosine trapezoids of opposite sign, ramps
        ``rise_time`` [s] > 0, plateaus from the lane offset).
    direction : "left" (first lobe +y, the car moves left; the occupant is loaded to the right
        first) or "right".
    start_time, end_hold : zero acceleration before and after [s] >= 0; dt : sample spacing [s] > 0.

    The lateral velocity returns to 0 (exactly for the samples) and the lateral displacement
    equals ``lane_offset`` (to O(dt^2): 5e-6 m for the defaults). ``sign_change_time`` is
    where a_y changes sign.
    """
    v = _positive("v", v)
    peak_lateral = _positive("peak_lateral", peak_lateral)
    lane_offset = _positive("lane_offset", lane_offset)
    rise_time = _positive("rise_time", rise_time)
    start_time = _positive("start_time", start_time, allow_zero=True)
    end_hold = _positive("end_hold", end_hold, allow_zero=True)
    dt = _positive("dt", dt)
    if direction not in ("left", "right"):
        raise ValueError(f"direction = {direction!r} is not known: use 'left' or 'right'")
    first_sign = 1.0 if direction == "left" else -1.0
    t, lateral, _, end, extra = _lane_change_profile(
        peak_lateral, lane_offset, shape, rise_time, start_time, end_hold, dt, first_sign
    )
    acceleration = np.zeros((t.size, 3))
    acceleration[:, 1] = lateral
    parameters = dict(
        v=v,
        peak_lateral=peak_lateral,
        lane_offset=lane_offset,
        shape=shape,
        direction=direction,
        start_time=start_time,
        end_time=end,
        end_hold=end_hold,
        dt=dt,
    )
    parameters.update(extra)
    return Pulse(t, acceleration, name="lane_change", parameters=parameters)


def _merge(pulses, name, parameters, stop_time=math.nan):
    """Sum of pulses on the union of their sample times (each stays exactly piecewise linear)."""
    t = pulses[0].time
    for p in pulses[1:]:
        t = np.union1d(t, p.time)
    acceleration = sum(p(t) for p in pulses)
    return Pulse(t, acceleration, name=name, parameters=parameters, stop_time=stop_time)


def combined(
    braking_pulse: Union[Pulse, dict, None] = None,
    lane_change_pulse: Union[Pulse, dict, None] = None,
    lane_change_delay: float = 0.0,
) -> Pulse:
    """Braking and a lane change at once (the paper's "next goal"; ``combined``).

    braking_pulse : a :class:`Pulse` or the keyword arguments of :func:`braking` (default: its defaults).
    lane_change_pulse : a :class:`Pulse` or the keyword arguments of :func:`lane_change` (default: its defaults).
    lane_change_delay : time shift [s] >= 0 of the lane change against the braking.

    The accelerations add (assumption A4: the lateral profile is prescribed in time, not
    rescaled as the car slows down). ``sign_change_time`` is the lateral one, ``t10`` and
    ``peak`` refer to |a| over both axes, ``stop_time`` is the braking's.
    """
    lane_change_delay = _positive("lane_change_delay", lane_change_delay, allow_zero=True)
    b = braking(**(braking_pulse or {})) if not isinstance(braking_pulse, Pulse) else braking_pulse
    lc = lane_change(**(lane_change_pulse or {})) if not isinstance(lane_change_pulse, Pulse) else lane_change_pulse
    if lane_change_delay > 0.0:
        lc = Pulse(
            np.concatenate([[0.0], lc.time + lane_change_delay]),
            np.vstack([np.zeros((1, 3)), lc.acceleration]),
            name=lc.name,
            parameters=lc.parameters,
        )
    return _merge(
        [b, lc],
        "combined",
        dict(braking=b.parameters, lane_change=lc.parameters, lane_change_delay=lane_change_delay),
        stop_time=b.stop_time,
    )


def from_csv(
    path,
    columns: Union[Sequence[Union[int, str]], Dict[str, Union[int, str]], None] = None,
    time_unit: str = "s",
    value_unit: str = "m/s^2",
    scale: float = 1.0,
    name: Optional[str] = None,
) -> Pulse:
    """A user's own vehicle pulse from a CSV file (checked as :func:`ephc.validation.signals.load_signal`).

    path : file; header optional.
    columns : which columns hold time and acceleration: a sequence (time, x[, y[, z]]) or a dict
        with keys "time" and any of "x", "y", "z"; entries are 0-based indices or header names.
        Default (0, 1): time and a_x. Axes not given are 0.
    time_unit : the file's time unit ("s", "ms"); value_unit : its acceleration unit ("m/s^2", "g",
        "mm/ms^2"); scale : a factor applied after the unit conversion (e.g. -1 for a file that
        stores the deceleration as positive: ephc's braking is -x).
    name : the pulse's name (default the file name).

    Returns a :class:`Pulse` (time (n,) [s] as in the file, acceleration (n, 3) [m/s^2]).
    Raises ValueError naming the file, the line and the column for a missing column, a value
    that is not a finite number, an empty file or a time that is not strictly increasing.
    """
    time_scale = _signals.unit_scale(time_unit, "time_unit")
    value_scale = _signals.unit_scale(value_unit, "value_unit")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale)):
        raise ValueError(f"scale = {scale!r} is out of range: must be a finite number")
    if columns is None:
        columns = (0, 1)
    if isinstance(columns, dict):
        unknown = set(columns) - {"time", "x", "y", "z"}
        if "time" not in columns or unknown or len(columns) < 2:
            raise ValueError(
                f"columns = {columns!r}: needs key 'time' and at least one of 'x', 'y', 'z' "
                f"(unknown keys: {sorted(unknown)})"
            )
        axes = [axis for axis in ("x", "y", "z") if axis in columns]
        wanted = [columns["time"]] + [columns[a] for a in axes]
    else:
        columns = list(columns)
        if not 2 <= len(columns) <= 4:
            raise ValueError(f"columns = {columns!r}: give (time, x[, y[, z]]), 2 to 4 entries")
        axes = ["x", "y", "z"][: len(columns) - 1]
        wanted = columns
    names = ["time"] + [f"a_{a}" for a in axes]
    values, line_numbers, labels = _signals.load_table(path, wanted, names)
    source = str(path)
    _signals._check_table(values, source, labels, names, line_numbers)
    t = values[:, 0] * time_scale
    acceleration = np.zeros((t.size, 3))
    for j, axis in enumerate(axes):
        acceleration[:, "xyz".index(axis)] = values[:, j + 1] * value_scale * scale
    return Pulse(
        t,
        acceleration,
        name=name or os.path.basename(source),
        parameters=dict(path=source, columns=list(wanted), time_unit=time_unit, value_unit=value_unit, scale=scale),
    )
