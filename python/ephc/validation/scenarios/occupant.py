"""Occupant manoeuvres: braking, lane change, combined; passive and active (docs/occupant_scenarios.md).

The occupant (:func:`ephc.validation.models.occupant.seated_occupant`) sits in the vehicle
frame (x forward, y left, z up); the vehicle pulse a(t) (:mod:`ephc.validation.pulses`,
or a user CSV) is the base acceleration, so every body feels -m a(t).

Passive and active (decision docs/decisions.md#occupant-passive-active):
- **passive**: every muscle keeps the open-loop stimulation that holds the
  seated posture (the feedforward, docs/equations.md#feedforward); no feedback. The occupant sits
  still before the pulse and is "relaxed" during it.
- **active**: the same open loop plus the lambda-PD feedback (docs/equations.md#hybrid-control).
  Targets: the initial lengths, except for the muscles that lengthen most in
  the passive response of the same pulse (a kinematic pre-simulation), whose
  targets drop to ``target_fraction`` (0.85, the middle of the paper's
  80-90 %) of their initial length from the pulse's t10 (10 % of its peak).
  "Lengthen most": the peak passive stretch l / l0 - 1 in [t10, end) (or up
  to the lateral sign change) is at least ``selection_level`` times the
  largest one of all muscles. Braking: feedback switched on at t10 (paper
  "Emergency braking"). A pulse whose lateral acceleration changes sign (lane
  change, combined): feedback on from the start and the targets reversed at
  the sign change, i.e. the selection mirrored left-right
  (:func:`mirror_muscles`; paper "Lane change").

Results: :class:`ManoeuvreResult` with ``time`` [s] and the marker excursions
relative to the start ``head_x``, ``head_y``, ``t5_x``, ``t5_y`` [mm]
(x forward, y left) plus per-muscle arrays.

Stages (each public, :func:`run_manoeuvre` chains them): :func:`build` (the seated
occupant, cached and never changed) -> :func:`drive` (pulse, target selection from the
passive pre-simulation, feedback times) -> :func:`simulate` (a fresh controller; the
pulse acts on the occupant's model for the run only) -> :func:`summarise`;
``save(result, folder)`` writes the files.
"""

import math
import os
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..._core import Curve
from ..._repr import compact_repr as _compact_repr
from ..progress import progress_of
from ..pulses import Pulse
from .common import (
    base_motion,
    check_bool,
    check_choice,
    check_int,
    check_real,
    deprecated_out_dir,
    options_from,
    run_solver,
    save,
    set_fields,
)

__all__ = [
    "CHANNELS",
    "ManoeuvreDrive",
    "ManoeuvreOptions",
    "ManoeuvreResult",
    "PLAUSIBILITY",
    "PLAUSIBILITY_SOURCE",
    "braking",
    "build",
    "combined",
    "controller",
    "default_occupant",
    "drive",
    "format_summary",
    "lane_change",
    "manoeuvre_figures",
    "mirror_muscles",
    "passive_and_active",
    "plot_manoeuvre",
    "run_manoeuvre",
    "save",
    "score_corridors",
    "select_targets",
    "simulate",
    "summarise",
    "summary_rows",
    "write_summary_tables",
]

#: Published plausibility ranges (docs/data.md#published-plausibility-ranges): medium-harsh braking in real traffic, forward
#: motion, head 97 +/- 47 mm, chest 55 +/- 26 mm (IRCOBI database entry 08358). The T5 marker stands for
#: the chest.
PLAUSIBILITY = {"braking": {"head_x": (97.0 - 47.0, 97.0 + 47.0), "t5_x": (55.0 - 26.0, 55.0 + 26.0)}}
#: Where PLAUSIBILITY comes from, as the figures' legends name it.
PLAUSIBILITY_SOURCE = "real-traffic braking, IRCOBI 08358"

#: A feedback switch-on time that never comes [s] (the passive runs).
_NEVER = 1.0e9


@dataclass(frozen=True)
class ManoeuvreOptions:
    """Options of one occupant manoeuvre run (:func:`run_manoeuvre`, :func:`braking`, :func:`lane_change`,
    :func:`combined`; docs/occupant_scenarios.md explains each default).

    - active: bool, default True: the open loop plus feedback (True) or the open loop alone (False, passive).
    - duration: float [s] or None, default None (the pulse's time span from min(0, its start)), > 0.
    - dt: float [s], default 5e-4 (docs/occupant_scenarios.md "Time step"), > 0 and <= duration.
    - record_every: int >= 1, default 4: record every k-th step.
    - target_fraction: float, default 0.85, in (0, 1]: the targeted muscles' target as a fraction of
      their initial length.
    - selection_level: float, default 0.5, in [0, 1]: a muscle is targeted if its peak passive stretch is
      at least this fraction of the largest (:func:`select_targets`).
    - reversal: "passive" (default: select again from the passive response after a lateral sign change)
      or "mirror" (the first selection mirrored left-right, :func:`mirror_muscles`).
    - kp: float or None, default None (the occupant's, 3): proportional gain per fibre l_opt, >= 0.
    - kd: float [s] or None, default None (the occupant's, 0.1 s), >= 0.
    - delay: float [s] or None, default None (the occupant's, 0.025 s), >= 0.

    Frozen; checked once here (TypeError / ValueError naming the field, the value and the range).
    """

    active: bool = True
    duration: Optional[float] = None
    dt: float = 5.0e-4
    record_every: int = 4
    target_fraction: float = 0.85
    selection_level: float = 0.5
    reversal: str = "passive"
    kp: Optional[float] = None
    kd: Optional[float] = None
    delay: Optional[float] = None

    def __post_init__(self):
        owner = type(self).__name__
        duration = check_real(owner, "duration", self.duration, low=0.0, low_open=True, unit="s", none="the pulse's")
        set_fields(
            self,
            active=check_bool(owner, "active", self.active),
            duration=duration,
            dt=check_real(owner, "dt", self.dt, low=0.0, low_open=True, high=duration, unit="s"),
            record_every=check_int(owner, "record_every", self.record_every, 1),
            target_fraction=check_real(
                owner, "target_fraction", self.target_fraction, low=0.0, high=1.0, low_open=True
            ),
            selection_level=check_real(owner, "selection_level", self.selection_level, low=0.0, high=1.0),
            reversal=check_choice(owner, "reversal", self.reversal, ("passive", "mirror")),
            kp=check_real(owner, "kp", self.kp, low=0.0, none="the occupant's"),
            kd=check_real(owner, "kd", self.kd, low=0.0, unit="s", none="the occupant's"),
            delay=check_real(owner, "delay", self.delay, low=0.0, unit="s", none="the occupant's"),
        )


#: The defaults of :class:`ManoeuvreOptions` that earlier releases listed here.
DEFAULTS = dict(
    dt=ManoeuvreOptions.dt,
    record_every=ManoeuvreOptions.record_every,
    target_fraction=ManoeuvreOptions.target_fraction,
    selection_level=ManoeuvreOptions.selection_level,
    reversal=ManoeuvreOptions.reversal,
)


@dataclass
class ManoeuvreResult:
    """One manoeuvre run (n records, m muscles).

    name, active; time (n,) [s]; head_x, head_y, head_z, t5_x, t5_y, t5_z (n,) [mm] relative to the start
    (x forward, y left, z up); markers (n, k, 3) [m] absolute in the vehicle frame, marker_names;
    q (n, n_dof); pulse (the ephc.validation.pulses.Pulse); acceleration (n, 3) [m/s^2] the vehicle's at the records;
    muscle_names (m,); muscle_length [m], stimulation, activation, force [N], target_length [m]: (n, m);
    targeted (windows, m) bool with window_starts (windows,) [s]; feedback_on [s];
    summary: peaks [mm] and their times [s]; scores: corridor scores per channel (if corridors given);
    wall_time [s] of the simulation; parameters; options: the ManoeuvreOptions of the run;
    files: paths written by the deprecated ``out_dir`` (``save`` returns its paths instead);
    problems: what the run's checks found (messages; empty: none, docs/decisions.md#scenario-checks).
    """

    name: str
    active: bool
    time: np.ndarray
    head_x: np.ndarray
    head_y: np.ndarray
    head_z: np.ndarray
    t5_x: np.ndarray
    t5_y: np.ndarray
    t5_z: np.ndarray
    markers: np.ndarray
    marker_names: List[str]
    q: np.ndarray
    pulse: Pulse
    acceleration: np.ndarray
    muscle_names: List[str]
    muscle_length: np.ndarray
    stimulation: np.ndarray
    activation: np.ndarray
    force: np.ndarray
    target_length: np.ndarray
    targeted: np.ndarray
    window_starts: np.ndarray
    feedback_on: float
    summary: Dict[str, float]
    wall_time: float
    parameters: Dict[str, object] = field(default_factory=dict)
    scores: Dict[str, object] = field(default_factory=dict)
    options: Optional["ManoeuvreOptions"] = None
    files: List[str] = field(default_factory=list)
    problems: List[str] = field(default_factory=list)

    def __repr__(self):
        return _compact_repr(self)

    def channel(self, name):
        """One excursion channel (n,) [mm] by name: head_x, head_y, head_z, t5_x, t5_y, t5_z."""
        if name not in ("head_x", "head_y", "head_z", "t5_x", "t5_y", "t5_z"):
            raise ValueError(f"channel = {name!r} is unknown: must be one of head_x, head_y, head_z, t5_x, t5_y, t5_z")
        return getattr(self, name)


@dataclass(frozen=True)
class ManoeuvreDrive:
    """:func:`drive`'s result, the run's inputs (w windows, m muscles).

    name: the run's label; pulse: the vehicle's ``Pulse`` (the base acceleration of the run);
    duration [s]: simulated time; active: feedback on (True) or the open loop alone;
    window_starts (w,) [s]: the feedback start and, if the lateral acceleration changes sign, that time;
    targeted (w, m) bool: the muscles whose targets drop in each window; targets: m ``ephc.Curve`` of
    time -> target length [m] (None for passive runs: the initial lengths); feedback_on [s]: when the
    feedback switches on (inf: never); passive_run: the passive ManoeuvreResult the targets were
    selected from (None for passive runs).
    """

    name: str
    pulse: Pulse
    duration: float
    active: bool
    window_starts: np.ndarray
    targeted: np.ndarray
    targets: Optional[Tuple[Curve, ...]]
    feedback_on: float
    passive_run: Optional[ManoeuvreResult] = None


_OCCUPANT_CACHE = {}


def default_occupant(**kwargs):
    """The seated occupant (``seated_occupant(**kwargs)``) built once per argument set and reused: building
    and the feedforward design take seconds, and an Occupant is never changed by a run."""
    from ..models.occupant import seated_occupant

    key = tuple(sorted(kwargs.items()))
    if key not in _OCCUPANT_CACHE:
        _OCCUPANT_CACHE[key] = seated_occupant(**kwargs)
    return _OCCUPANT_CACHE[key]


def build(**occupant_options):
    """Stage 1: the seated occupant of ``seated_occupant(**occupant_options)`` (default the documented
    one), cached (:func:`default_occupant`). Returns an immutable ``Occupant``."""
    return default_occupant(**occupant_options)


def _pulse(pulse, default):
    from .. import pulses

    if pulse is None:
        return default()
    if isinstance(pulse, pulses.Pulse):
        return pulse
    if isinstance(pulse, (str, os.PathLike)):
        return pulses.from_csv(pulse)
    raise TypeError(f"pulse must be None, an ephc.validation.pulses.Pulse or a CSV path, got {type(pulse).__name__}")


def _windows(pulse, start):
    """Window start times [s]: the feedback start and, if the lateral acceleration changes sign, that time."""
    starts = [start]
    s = getattr(pulse, "sign_change_time", math.nan)
    if math.isfinite(s) and s > start:
        starts.append(float(s))
    return np.array(starts)


def select_targets(time, lengths, lengths0, window_starts, selection_level=0.5):
    """Which muscles lengthen most in each window (windows, m) bool.

    time (n,) [s]; lengths (n, m) [m] of the passive pre-simulation; lengths0 (m,) [m] initial lengths;
    window_starts (w,) [s] increasing. In window k ([starts[k], starts[k+1]) or to the end), muscle i is
    selected if its peak stretch l/l0 - 1 there is > 0 and >= selection_level times the largest peak stretch.
    """
    time = np.asarray(time, float)
    stretch = np.asarray(lengths, float) / np.asarray(lengths0, float) - 1.0
    out = np.zeros((len(window_starts), stretch.shape[1]), bool)
    for k, start in enumerate(window_starts):
        end = window_starts[k + 1] if k + 1 < len(window_starts) else np.inf
        inside = (time >= start) & (time < end)
        if not np.any(inside):
            continue
        peak = stretch[inside].max(axis=0)
        top = peak.max()
        if top > 0:
            out[k] = (peak > 0) & (peak >= selection_level * top)
    return out


def mirror_muscles(names):
    """Index (m,) of each muscle's left-right mirror: suffix "_l" <-> "_r" (MyoTorso), "<name>_L" <-> "<name>"
    (the Mortensen neck's left muscles carry "_L", the right ones no suffix); a muscle without a partner maps
    to itself."""
    index = {n: i for i, n in enumerate(names)}
    out = np.arange(len(names))
    for i, n in enumerate(names):
        if n.endswith("_l"):
            partner = n[:-2] + "_r"
        elif n.endswith("_r"):
            partner = n[:-2] + "_l"
        elif n.endswith("_L"):
            partner = n[:-2]
        else:
            partner = n + "_L"
        out[i] = index.get(partner, i)
    return out


def _target_curves(lengths0, targeted, window_starts, fraction):
    """Per-muscle target curves: l0, dropping to fraction * l0 in the windows where a muscle is targeted
    (1 microsecond ramps, flat outside, as docs/decisions.md#feedforward-design)."""
    curves = []
    ramp = 1.0e-6
    for i, l0 in enumerate(lengths0):
        xs, ys = [-1.0e3], [l0]
        for k, start in enumerate(window_starts):
            value = fraction * l0 if targeted[k, i] else l0
            xs += [start, start + ramp]
            ys += [ys[-1], value]
        xs.append(1.0e3 + window_starts[-1])
        ys.append(ys[-1])
        curves.append(Curve(np.array(xs), np.array(ys)))
    return curves


def _summary(res_fields):
    t = res_fields["time"]
    out = {}
    for ch in ("head_x", "head_y", "t5_x", "t5_y"):
        v = res_fields[ch]
        k_max, k_min = int(np.argmax(v)), int(np.argmin(v))
        out[f"{ch}_max"], out[f"{ch}_max_time"] = float(v[k_max]), float(t[k_max])
        out[f"{ch}_min"], out[f"{ch}_min_time"] = float(v[k_min]), float(t[k_min])
        out[f"{ch}_peak"] = float(np.max(np.abs(v)))
    return out


def drive(occupant, pulse, options=None, name="manoeuvre", passive_run=None):
    """Stage 2: the run's inputs (a :class:`ManoeuvreDrive`).

    occupant: an ``Occupant`` (:func:`build`); pulse: the vehicle's ``ephc.validation.pulses.Pulse``;
    options: :class:`ManoeuvreOptions`; name: the run's label; passive_run: a passive ManoeuvreResult of
    the same pulse to select the targets from (active runs; default: run it now).
    Braking: feedback from the pulse's t10 (paper "Emergency braking"); a lateral sign change (lane
    change, combined): feedback from the start (paper "Lane change"), targets from t10 and reversed at
    the sign change.
    """
    options = options_from(ManoeuvreOptions, options, {}, "drive")
    if not isinstance(pulse, Pulse):
        raise TypeError(f"pulse must be an ephc.validation.pulses.Pulse, got {type(pulse).__name__}")
    duration = float(pulse.time[-1] - min(pulse.time[0], 0.0)) if options.duration is None else options.duration
    m = occupant.n_muscles
    t10 = float(pulse.t10) if math.isfinite(pulse.t10) else 0.0
    starts = _windows(pulse, t10)
    feedback_on = 0.0 if len(starts) > 1 else t10
    targeted = np.zeros((len(starts), m), bool)
    targets = None
    if options.active:
        if passive_run is None:
            passive_run = _passive_run(occupant, name, pulse, replace(options, active=False, duration=duration))
        if options.reversal == "mirror":
            targeted = select_targets(
                passive_run.time, passive_run.muscle_length, occupant.lengths0, starts[:1], options.selection_level
            )
            if len(starts) > 1:  # lateral sign change: the selection mirrored left-right from there
                targeted = np.vstack([targeted, targeted[0][mirror_muscles(occupant.muscle_names)][None, :]])
        else:
            targeted = select_targets(
                passive_run.time, passive_run.muscle_length, occupant.lengths0, starts, options.selection_level
            )
        targets = tuple(_target_curves(occupant.lengths0, targeted, starts, options.target_fraction))
    return ManoeuvreDrive(
        name=name,
        pulse=pulse,
        duration=duration,
        active=options.active,
        window_starts=starts,
        targeted=targeted,
        targets=targets,
        feedback_on=feedback_on if options.active else math.inf,
        passive_run=passive_run if options.active else None,
    )


#: Passive pre-simulations kept per occupant (the last few, by their inputs): see :func:`_passive_run`.
#: Keyed by the occupant's identity (an Occupant holds arrays: it is not hashable); an entry goes with its occupant.
_PASSIVE_RUNS: Dict[int, "OrderedDict"] = {}
_PASSIVE_RUNS_KEPT = 2
_PASSIVE_RUNS_LOCK = threading.Lock()


def _passive_run(occupant, name, pulse, options):
    """The passive run of ``pulse`` that an active run selects its targets from (:func:`drive`), reused by
    its inputs: the same occupant (identity: it is never changed), label, pulse samples and options give the
    same run, so a repeated active run (a study varying its gains) simulates it once
    (docs/decisions.md#passive-run-reuse, "An active run reuses its passive pre-simulation"). The result
    is shared: its arrays are read-only. The options that act only on feedback (never on in a passive run) or on the target
    selection do not enter the key, so a study varying the gains, the delay or the selection shares one
    passive run (tests/test_scenario_stages.py checks that such passive runs are bit-identical)."""
    key = (name, pulse.name, pulse.time.tobytes(), pulse.acceleration.tobytes(), _passive_key(options))
    with _PASSIVE_RUNS_LOCK:
        kept = _PASSIVE_RUNS.get(id(occupant))
        if kept is None:
            kept = _PASSIVE_RUNS[id(occupant)] = OrderedDict()
            weakref.finalize(occupant, _PASSIVE_RUNS.pop, id(occupant), None)
        if key in kept:
            kept.move_to_end(key)
            return _as_run_with(kept[key], options)
    run = run_manoeuvre(name, pulse, options, occupant=occupant)
    for value in vars(run).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    with _PASSIVE_RUNS_LOCK:
        kept[key] = run
        while len(kept) > _PASSIVE_RUNS_KEPT:
            kept.popitem(last=False)
    return run


def _as_run_with(run, options):
    """A kept passive run as the run with ``options`` (the same arrays; its options and parameters those
    given: they may differ from the kept run's in fields the passive run does not read)."""
    if run.options == options:
        return run
    parameters = dict(
        run.parameters,
        target_fraction=options.target_fraction,
        selection_level=options.selection_level,
        reversal=options.reversal,
    )
    return replace(run, options=options, parameters=parameters)


def _passive_key(options):
    """``options`` with the fields a passive run does not read (gains, delay, target selection) at their
    defaults: the part of the options that a passive run's result depends on."""
    defaults = ManoeuvreOptions()
    return replace(
        options,
        kp=None,
        kd=None,
        delay=None,
        target_fraction=defaults.target_fraction,
        selection_level=defaults.selection_level,
        reversal=defaults.reversal,
    )


def controller(occupant, drive, options=None):
    """A fresh ``ephc.Controller`` for the run: the occupant's open loop, the drive's targets and feedback
    switch-on (passive: the initial lengths, feedback never on), the options' gains and delay."""
    options = ManoeuvreOptions() if options is None else options
    ctrl = occupant.controller(kp=options.kp, kd=options.kd, delay=options.delay)
    ctrl.set_open_loop(occupant.feedforward.stimulation)
    if drive.active:
        ctrl.set_target_length(list(drive.targets))
        ctrl.set_feedback_on(np.full(occupant.n_muscles, float(drive.feedback_on)))
    else:
        ctrl.set_target_length(occupant.lengths0)
        ctrl.set_feedback_on(np.full(occupant.n_muscles, _NEVER))
    return ctrl


def simulate(occupant, drive, options=None):
    """Stage 3: the run from the occupant's seated posture at rest, RK4, with a fresh :func:`controller`;
    the pulse is the model's base acceleration for this run only. Returns a
    :class:`~ephc.validation.scenarios.common.RawRun`."""
    options = ManoeuvreOptions() if options is None else options
    ctrl = controller(occupant, drive, options)
    n_steps = int(round(drive.duration / options.dt))
    with base_motion(occupant.model, acceleration=drive.pulse.curves()):
        return run_solver(
            occupant.model, ctrl, occupant.q0, dt=options.dt, n_steps=n_steps, record_every=options.record_every
        )


def summarise(occupant, drive, options, run, corridors=None, references=None):
    """Stage 4: the :class:`ManoeuvreResult` of a run: marker excursions relative to the start [mm], the
    per-muscle records, peaks and (with corridors / references) the scores (:func:`score_corridors`)."""
    sim = run.result
    m = occupant.n_muscles
    rel = (sim.markers - sim.markers[0]) * 1000.0
    head, t5 = occupant.markers["head"], occupant.markers["T5"]
    t = np.asarray(sim.time)
    fields_ = dict(
        time=t,
        head_x=rel[:, head, 0],
        head_y=rel[:, head, 1],
        head_z=rel[:, head, 2],
        t5_x=rel[:, t5, 0],
        t5_y=rel[:, t5, 1],
        t5_z=rel[:, t5, 2],
    )
    if drive.active:
        target_length = np.stack([np.asarray(c(t)) for c in drive.targets], axis=1)
    else:
        target_length = np.broadcast_to(occupant.lengths0, (len(t), m)).copy()
    result = ManoeuvreResult(
        name=drive.name,
        active=drive.active,
        **fields_,
        markers=np.asarray(sim.markers),
        marker_names=list(sim.marker_names),
        q=np.asarray(sim.q),
        pulse=drive.pulse,
        acceleration=drive.pulse(t),
        muscle_names=occupant.muscle_names,
        muscle_length=np.asarray(sim.muscle_length),
        stimulation=np.asarray(sim.stimulation),
        activation=np.asarray(sim.activation),
        force=np.asarray(sim.force),
        target_length=target_length,
        targeted=drive.targeted,
        window_starts=drive.window_starts,
        feedback_on=drive.feedback_on,
        summary=_summary(fields_),
        wall_time=run.wall_time,
        parameters=dict(
            dt=options.dt,
            duration=drive.duration,
            record_every=options.record_every,
            target_fraction=options.target_fraction,
            selection_level=options.selection_level,
            reversal=options.reversal,
            n_muscles=m,
            n_dof=occupant.model.n_dof,
            occupant=occupant.parameters,
        ),
        options=options,
        problems=list(run.problems),
    )
    if corridors or references:
        result.scores = score_corridors(result, corridors, references)
    return result


def _options(options, fields, where):
    """ManoeuvreOptions from a one-call function's arguments; a bool in place of the options is
    ``active`` (the old positional argument)."""
    if isinstance(options, (bool, np.bool_)):
        fields = dict(fields, active=bool(options))
        options = None
    return options_from(ManoeuvreOptions, options, fields, where)


def run_manoeuvre(
    name,
    pulse,
    options=None,
    *,
    occupant=None,
    passive_run=None,
    corridors=None,
    references=None,
    out_dir=None,
    plots=True,
    progress=None,
    **fields,
):
    """Runs one manoeuvre: :func:`drive`, :func:`simulate`, :func:`summarise` in one call.

    name : label ("braking", "lane_change", "combined", or the user's).
    pulse : ephc.validation.pulses.Pulse (the vehicle's acceleration).
    options : :class:`ManoeuvreOptions` (active, duration, dt, record_every, target_fraction,
        selection_level, reversal, kp, kd, delay); ``fields``: overrides of its fields.
    occupant : an ``Occupant`` (default: :func:`default_occupant`).
    passive_run : a passive ManoeuvreResult of the same pulse to select the targets from (default: run it).
    corridors, references : {channel: corridor / reference signal} scored with ephc.validation.scoring (see
        :func:`score_corridors`).
    progress : None (silent), True (a bar on a terminal, else a line per stage), "bar", "log", a callable
        ``(done, total, label)`` or an ``ephc.validation.progress.Progress``.
    out_dir, plots : deprecated (until ephc 0.3): write with ``save(result, folder, occupant=..., ...)``.
    Returns a :class:`ManoeuvreResult`.
    """
    options = _options(options, fields, "run_manoeuvre")
    label = f"{name} {'active' if options.active else 'passive'}"
    with progress_of(progress, 3 + (occupant is None), label) as report:
        if occupant is None:
            with report.stage("build occupant"):
                occupant = default_occupant()
        pre = " (and its passive pre-simulation)" if options.active and passive_run is None else ""
        with report.stage(f"drive {label}{pre}"):
            inputs = drive(occupant, pulse, options, name=name, passive_run=passive_run)
        with report.stage(f"simulate {label}"):
            run = simulate(occupant, inputs, options)
        with report.stage(f"summarise {label}"):
            result = summarise(occupant, inputs, options, run, corridors, references)
    result.files = deprecated_out_dir(
        "run_manoeuvre",
        out_dir,
        lambda folder: save(result, folder, occupant=occupant, corridors=corridors, references=references, plots=plots),
    )
    return result


@save.register
def _save_run(result: ManoeuvreResult, folder, occupant=None, corridors=None, references=None, plots=True):
    """``<name>_<passive|active>_summary.txt`` (:func:`format_summary`) and, with plots, the figures and
    tables of :func:`plot_manoeuvre` for this run; returns the paths."""
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"{result.name}_{'active' if result.active else 'passive'}_summary.txt")
    with open(path, "w") as handle:
        handle.write(format_summary([result]) + "\n")
    return [path] + (plot_manoeuvre([result], folder, occupant, corridors, references) if plots else [])


@save.register(list)
@save.register(tuple)
def _save_runs(results, folder, occupant=None, corridors=None, references=None, plots=True):
    """Runs of one manoeuvre (e.g. passive and active): with plots the figures and tables of
    :func:`plot_manoeuvre`, else the tables alone (:func:`write_summary_tables`); returns the paths."""
    results = list(results)
    if not results or not all(isinstance(r, ManoeuvreResult) for r in results):
        raise TypeError("save: a sequence of results must hold one or more ManoeuvreResults (of one manoeuvre)")
    os.makedirs(folder, exist_ok=True)
    if plots:
        return plot_manoeuvre(results, folder, occupant, corridors, references)
    return write_summary_tables(results, folder)


CHANNELS = ("head_x", "head_y", "t5_x", "t5_y")


def score_corridors(result, corridors=None, references=None):
    """Scores result channels (ephc.validation.scoring.score): {channel: ephc.validation.scoring.Score}.

    corridors : {channel: corridor}, references : {channel: reference signal}; channel one of head_x, head_y,
    t5_x, t5_y (also head_z, t5_z); a corridor is a (time [s], lower, upper [mm]) file path, an (m, 3) array
    or an ephc.validation.signals.Corridor and must cover the result's time span (else ValueError from ephc.validation.scoring); a reference is a
    (time [s], value [mm]) path, (k, 2) array or ephc.validation.signals.Signal (ISO/TS 18571 rating).
    """
    from .. import scoring

    corridors, references = dict(corridors or {}), dict(references or {})
    out = {}
    for channel in list(corridors) + [c for c in references if c not in corridors]:
        values = result.channel(channel)
        out[channel] = scoring.score(
            np.column_stack([result.time, values]),
            corridor=corridors.get(channel),
            reference=references.get(channel),
            name=channel,
        )
    return out


def _stick_points(occupant, q):
    """Chain points (pelvis origin, lumbar joint, thorax joint, T5, T1, head CG or head, head marker) [m]."""
    model = occupant.model
    positions, _ = model.body_poses(q)
    names = model.body_names
    t = occupant.torso
    markers = model.marker_positions(q)
    pts = [
        positions[names.index(t.pelvis)],
        positions[names.index(t.lumbar)],
        positions[names.index(t.thorax)],
        markers[occupant.markers["T5"]],
    ]
    hn = occupant.head_neck
    if isinstance(hn, dict):
        pts.append(markers[occupant.markers["head"]])
    else:
        pts += [markers[hn.markers["t1"]], markers[hn.markers["head_cg"]], markers[hn.markers["head_ear"]]]
    return np.array(pts)


def manoeuvre_figures(results, occupant=None, corridors=None, references=None, snapshots=6):
    """{file name: matplotlib Figure} of :func:`plot_manoeuvre` (the caller saves and closes them): one
    excursion figure per channel (the runs in ``results``, e.g. passive and active, over the channel's
    corridor and, where :func:`summary_rows` checks the peak against a published range
    (:data:`PLAUSIBILITY`), that range as a band) and a stick-figure snapshot sequence per run."""
    from . import plotting

    occupant = default_occupant() if occupant is None else occupant
    results = list(results)
    name = results[0].name
    corridors, references = dict(corridors or {}), dict(references or {})
    figures = {}
    t = results[0].time
    for channel in CHANNELS:
        signals = {("active" if r.active else "passive"): r.channel(channel) for r in results}
        ref = {"reference": references[channel]} if channel in references else None
        figures[f"{name}_{channel}.png"] = plotting.excursion_figure(
            t,
            signals,
            corridor=corridors.get(channel),
            references=ref,
            title=f"{name}: {channel} (relative to the start)",
            ylabel=f"{channel} [mm]",
            peak_range=PLAUSIBILITY.get(name, {}).get(channel),
            peak_range_label=f"published range of the peak ({PLAUSIBILITY_SOURCE})",
        )
    labels = ["pelvis", "lumbar", "thorax", "T5"] + (
        ["head"] if isinstance(occupant.head_neck, dict) else ["T1", "head CG", "head ear"]
    )
    for r in results:
        rows = np.linspace(0, len(r.time) - 1, snapshots).astype(int)
        frames = [_stick_points(occupant, r.q[k]) for k in rows]
        label = "active" if r.active else "passive"
        figures[f"{name}_{label}_sticks.png"] = plotting.stick_figure(
            r.time[rows], frames, labels=labels, scale=1000.0, title=f"{name} {label}"
        )
    return figures


def plot_manoeuvre(results, out_dir, occupant=None, corridors=None, references=None, snapshots=6):
    """Writes the figures of :func:`manoeuvre_figures` into out_dir and the summary table
    (``<name>_summary.txt`` and ``.md``). occupant: the one the runs used (default :func:`default_occupant`).
    Returns the paths."""
    from . import plotting

    figures = manoeuvre_figures(results, occupant, corridors, references, snapshots)
    paths = []
    try:
        while figures:
            file_name, figure = next(iter(figures.items()))
            del figures[file_name]
            paths.append(plotting._save(figure, os.path.join(out_dir, file_name), 120))
    finally:
        for figure in figures.values():  # the ones not saved after an error
            plotting._pyplot().close(figure)
    return paths + write_summary_tables(list(results), out_dir)


def write_summary_tables(results, folder):
    """``<name>_summary.txt`` and ``.md``: the :func:`summary_rows` of the runs as tables; returns the paths."""
    from . import plotting

    table = summary_rows(results)
    paths = []
    for suffix, markdown in ((".txt", False), (".md", True)):
        path = os.path.join(folder, f"{results[0].name}_summary{suffix}")
        with open(path, "w") as handle:
            handle.write(plotting.summary_table(table, markdown=markdown) + "\n")
        paths.append(path)
    return paths


def summary_rows(results):
    """One dict per run: peaks [mm] of the four channels (max forward / left, min), their times [s], the
    plausibility check for braking, corridor scores, wall time [s]."""
    rows = []
    for r in results:
        s = r.summary
        row = dict(run=f"{r.name} {'active' if r.active else 'passive'}")
        for ch in CHANNELS:
            row[f"{ch}_max"] = s[f"{ch}_max"]
            row[f"{ch}_min"] = s[f"{ch}_min"]
        ranges = PLAUSIBILITY.get(r.name, {})
        for ch, (lo, hi) in ranges.items():
            row[f"{ch}_plausible"] = bool(lo <= s[f"{ch}_max"] <= hi)
        for ch, sc in r.scores.items():
            if sc.fraction_inside is not None:
                row[f"{ch}_inside"] = sc.fraction_inside
            if sc.iso is not None:
                row[f"{ch}_iso"] = sc.iso.overall
        row["wall_s"] = r.wall_time
        rows.append(row)
    return rows


def passive_and_active(
    name,
    pulse=None,
    corridors=None,
    references=None,
    out_dir=None,
    occupant=None,
    options=None,
    progress=None,
    **fields,
):
    """Runs ``name`` ("braking", "lane_change", "combined") passive and active with the same pulse (the
    active run selects its targets from the passive one) and scores the corridors.

    pulse: a Pulse or a CSV path (default the manoeuvre's); options / ``fields``: :class:`ManoeuvreOptions`
    (``active`` is set for each run); progress: as :func:`run_manoeuvre`. out_dir: deprecated (until
    ephc 0.3): ``save([passive, active], folder, ...)`` writes the plots and the summary table. Returns
    (passive, active, paths written).
    """
    from .. import pulses

    defaults = {"braking": pulses.braking, "lane_change": pulses.lane_change, "combined": pulses.combined}
    if name not in defaults:
        raise ValueError(f"scenario = {name!r} is unknown: must be one of {sorted(defaults)}")
    options = options_from(ManoeuvreOptions, options, fields, "passive_and_active")
    pulse = _pulse(pulse, defaults[name])
    with progress_of(progress, 6 + (occupant is None), name.replace("_", " ")) as report:
        if occupant is None:
            with report.stage("build occupant"):
                occupant = default_occupant()
        passive = run_manoeuvre(
            name,
            pulse,
            replace(options, active=False),
            occupant=occupant,
            corridors=corridors,
            references=references,
            progress=report,
        )
        active = run_manoeuvre(
            name,
            pulse,
            replace(options, active=True),
            occupant=occupant,
            passive_run=passive,
            corridors=corridors,
            references=references,
            progress=report,
        )
    paths = deprecated_out_dir(
        "passive_and_active",
        out_dir,
        lambda folder: save([passive, active], folder, occupant=occupant, corridors=corridors, references=references),
    )
    return passive, active, paths


def format_summary(results):
    """Summary table (text) of one or more ManoeuvreResults: peaks [mm] and their times [s]."""
    lines = [
        f"{'run':<24} {'head_x max':>11} {'head_y min/max':>17} {'T5_x max':>9} {'T5_y min/max':>15} {'wall [s]':>8}"
    ]
    for r in results:
        s = r.summary
        label = f"{r.name} {'active' if r.active else 'passive'}"
        lines.append(
            f"{label:<24} {s['head_x_max']:11.1f} {s['head_y_min']:8.1f}/{s['head_y_max']:<8.1f} "
            f"{s['t5_x_max']:9.1f} {s['t5_y_min']:7.1f}/{s['t5_y_max']:<7.1f} {r.wall_time:8.2f}"
        )
    for r in results:
        lines += [f"  problem ({r.name} {'active' if r.active else 'passive'}): {p}" for p in r.problems]
    return "\n".join(lines)


def _scenario(name, default_pulse, options, pulse, fields):
    return run_manoeuvre(name, _pulse(pulse, default_pulse), _options(options, {}, name), **fields)


def braking(options=None, pulse=None, **fields):
    """Emergency braking 50 km/h -> 0, peak 10 m/s^2 (ephc.validation.pulses.braking, or ``pulse``: a Pulse
    or a CSV path). options: :class:`ManoeuvreOptions` (or True / False: ``active``); the other arguments
    and the field overrides as :func:`run_manoeuvre`. Returns a :class:`ManoeuvreResult`."""
    from .. import pulses

    return _scenario("braking", pulses.braking, options, pulse, fields)


def lane_change(options=None, pulse=None, **fields):
    """Lane change at 50 km/h, lateral +-10 m/s^2 (ephc.validation.pulses.lane_change or ``pulse``); targets
    reversed where the lateral acceleration changes sign. Arguments as :func:`braking`. Returns a
    :class:`ManoeuvreResult`."""
    from .. import pulses

    return _scenario("lane_change", pulses.lane_change, options, pulse, fields)


def combined(options=None, pulse=None, **fields):
    """Braking and lane change at once (ephc.validation.pulses.combined or ``pulse``). Arguments as
    :func:`braking`. Returns a :class:`ManoeuvreResult`."""
    from .. import pulses

    return _scenario("combined", pulses.combined, options, pulse, fields)
