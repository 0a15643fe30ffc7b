"""The ``ephc`` command line.

Per-scenario options come from the scenario's frozen options dataclass (its fields, their types and
the ``- name: ...`` lines of its docstring) through :func:`add_options_arguments` and
:func:`options_from_args`, so the command line and the Python API cannot drift apart.
"""

import argparse
import dataclasses
import os
import re
import sys
import typing

from . import __version__

# ------------------------------------------------------------------ options dataclass <-> argparse
_NAMES = re.compile(r"(?:^|;\s+)([a-z_][a-z0-9_]*(?:,\s*[a-z_][a-z0-9_]*)*):\s")
#: The namespace attribute that keeps the text of each option as typed ({field name: text}).
_TYPED = "_ephc_option_text"


def option_docs(cls):
    """{field name: its documentation} of an options dataclass, from the ``- name: text`` lines of its
    docstring (a line may document several fields, ``- start_deg, end_deg: ...``, or several segments,
    ``- duration: ...; dt: ...``). Fields without a line are missing from the result."""
    names = {f.name for f in dataclasses.fields(cls)}
    bullets, current = [], None
    for line in (cls.__doc__ or "").splitlines():
        stripped = line.strip()
        if stripped.startswith("- "):
            current = [stripped[2:]]
            bullets.append(current)
        elif current is not None and stripped and line.startswith("  ") and not stripped.startswith("-"):
            current.append(stripped)
        else:
            current = None
    docs = {}
    for bullet in bullets:
        text = " ".join(bullet)
        starts = [m for m in _NAMES.finditer(text) if all(n.strip() in names for n in m.group(1).split(","))]
        for k, match in enumerate(starts):
            end = starts[k + 1].start() if k + 1 < len(starts) else len(text)
            body = text[match.end() : end].strip().rstrip(";").strip()
            body = re.sub(r":\w+:`~?([^`]*)`", r"\1", body).replace("``", "")  # reST roles and literals
            for name in match.group(1).split(","):
                docs.setdefault(name.strip(), body)
    return docs


def _flag(name):
    return "--" + name.replace("_", "-")


def _kind(hint):
    """(base type, optional, length) of a field's annotation: float, int, str or bool; optional when None
    is allowed; length n for a fixed-length tuple of n values (None otherwise)."""
    optional = False
    if typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional = len(args) < len(typing.get_args(hint))
        hint = args[0] if len(args) == 1 else str
    if typing.get_origin(hint) is tuple:
        items = typing.get_args(hint)
        if items and Ellipsis not in items:
            return items[0], optional, len(items)
        return str, optional, None
    return (hint if hint in (float, int, str, bool) else str), optional, None


def _converter(base, optional):
    def convert(text):
        if optional and text.lower() == "none":
            return None
        try:
            return base(text)
        except ValueError:
            kind = {float: "a number", int: "an integer"}.get(base, base.__name__)
            none = " or none" if optional else ""
            raise ValueError(f"expected {kind}{none}, got {text!r}") from None

    return convert


class _OptionAction(argparse.Action):
    """Stores an options field's value converted from its text and keeps the text as typed."""

    def __init__(self, option_strings, dest, convert=None, **kwargs):
        self.convert = convert
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        texts = values if isinstance(values, list) else [values]
        try:
            converted = [self.convert(text) for text in texts]
        except ValueError as error:
            raise argparse.ArgumentError(self, str(error)) from None
        setattr(namespace, self.dest, tuple(converted) if isinstance(values, list) else converted[0])
        typed = dict(getattr(namespace, _TYPED, {}))
        typed[self.dest] = " ".join(texts)
        setattr(namespace, _TYPED, typed)


class _BoolOptionAction(argparse.Action):
    """``--name`` / ``--no-name`` of a bool options field; keeps the flag as typed."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, not option_string.startswith("--no-"))
        typed = dict(getattr(namespace, _TYPED, {}))
        typed[self.dest] = option_string
        setattr(namespace, _TYPED, typed)


def add_options_arguments(parser, cls, exclude=(), group=None):
    """Adds one ``--field-name`` argument per field of the options dataclass ``cls`` to ``parser``
    (an ``argparse.ArgumentParser`` or argument group) and returns the group they went into.

    The help of each is the field's line of the class docstring (type, units, default, range:
    :func:`option_docs`); its value is converted by the field's annotation (float, int, str, a tuple
    of n numbers: n values, Optional: also ``none``; bool: ``--name`` / ``--no-name``) and checked
    later, with every other field, by ``cls`` itself (:func:`options_from_args`). Defaults are left to
    ``cls``: a field not given is not in the namespace. exclude : field names not to add (e.g. one the
    command sets itself); group : the title of a new argument group (default "<cls> options").
    Raises TypeError if a field has no docstring line (the help would be empty).
    """
    docs = option_docs(cls)
    hints = typing.get_type_hints(cls)
    target = parser.add_argument_group(group or f"{cls.__name__} options")
    for f in dataclasses.fields(cls):
        if f.name in exclude:
            continue
        if f.name not in docs:
            raise TypeError(f"add_options_arguments: {cls.__name__}.{f.name} has no '- {f.name}: ...' docstring line")
        help_text = docs[f.name].replace("%", "%%")
        base, optional, length = _kind(hints[f.name])
        if base is bool and length is None:
            target.add_argument(
                _flag(f.name),
                "--no-" + f.name.replace("_", "-"),
                dest=f.name,
                action=_BoolOptionAction,
                nargs=0,
                default=argparse.SUPPRESS,
                help=help_text,
            )
            continue
        metavar = {float: "X", int: "N", str: "TEXT"}.get(base, "X")
        target.add_argument(
            _flag(f.name),
            dest=f.name,
            action=_OptionAction,
            convert=_converter(base, optional),
            nargs=length,
            metavar=metavar if length is None else tuple(f"{metavar}{i + 1}" for i in range(length)),
            default=argparse.SUPPRESS,
            help=help_text,
        )
    return target


def options_from_args(args, cls, base=None, exclude=()):
    """The options ``cls`` of the parsed ``args``: ``base`` (an instance of ``cls``, default
    ``cls()``) with the fields given on the command line replaced (those :func:`add_options_arguments`
    added, except ``exclude``). Raises ValueError naming the option as typed (``--kp -3``) and the
    allowed range when ``cls`` refuses a value."""
    base = cls() if base is None else base
    names = [f.name for f in dataclasses.fields(cls) if f.name not in exclude]
    given = {name: getattr(args, name) for name in names if name in vars(args)}
    try:
        return dataclasses.replace(base, **given)
    except (TypeError, ValueError) as error:
        raise ValueError(_user_message(str(error), cls, vars(args).get(_TYPED, {}), base, given)) from None


def _user_message(message, cls, typed, base, given):
    """A check's message with its ``Class: field = value`` part as the option the user typed."""
    for name in [f.name for f in dataclasses.fields(cls)]:
        value = given.get(name, getattr(base, name))
        stem = f"{cls.__name__}: {name} = {value!r}"
        if stem in message:
            said = f"{_flag(name)} {typed[name]}" if name in typed else f"{_flag(name)} (default {value!r})"
            if name in typed and typed[name].startswith("--"):
                said = typed[name]
            message = message.replace(stem, said, 1)
            # "None (its meaning) or <range>": on the command line None is the option left out
            return re.sub(r"must be None \(([^)]*)\) or (.*)$", r"must be \2 (left out: \1)", message)
    return message


def _demo(args):
    from .demo import plot, run_demo, summary

    def progress(fraction):
        print(f"\r  running {fraction * 100:3.0f} %", end="" if fraction < 1 else "\n", flush=True)

    show_progress = not args.quiet and sys.stdout.isatty()
    demo = run_demo(args.muscles, args.duration, args.dt, progress=progress if show_progress else None)
    print(summary(demo))
    if not args.no_plot:
        os.makedirs(args.out, exist_ok=True)
        path = plot(demo, os.path.join(args.out, "ephc_demo.png"))
        print(f"  plot             {path}")
    return 0


def _export_user_subroutine(args):
    from .export import write_user_subroutine
    from .export.user_subroutine import history_size
    from .model_file import load

    controller, extras = load(args.model)
    write_user_subroutine(controller, args.output, units=args.units, names=extras.names)
    print(
        f"wrote {args.output}: {controller.n_muscles} muscles, units {args.units}, "
        f"EPHC_USER_NHV {history_size(controller.delay_slots)} history doubles per element"
    )
    return 0


def _export_keyword_deck(args):
    from .model_file import load

    controller, extras = load(args.model)
    origins, insertions = extras.geometry()  # a clear error before any deck is written
    from .export import write_keyword_deck

    activation = time = None
    source = "the keyword-only controller"
    if args.alm == "curves":
        time, activation = _held_activation(controller, origins, insertions, args.duration, args.dt)
        source = f"activation curves of the controller at the deck's lengths, {args.duration:g} s at dt {args.dt:g} s"
    write_keyword_deck(
        controller,
        args.output,
        origins,
        insertions,
        alm=args.alm,
        activation=activation,
        time=time,
        units=args.units,
        title=extras.title,
        delay_stages=args.delay_stages,
    )
    print(f"wrote {args.output}: {controller.n_muscles} muscles, alm {args.alm} ({source}), units {args.units}")
    return 0


def _held_activation(controller, origins, insertions, duration, dt):
    """(time (k,) [s], activation (k, n)) of ``controller`` run with every muscle held at its deck length
    |insertion - origin| [m] (velocity 0) for ``duration`` [s] at step ``dt`` [s]."""
    import numpy as np

    for name, value in (("--duration", duration), ("--dt", dt)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} {value:g} is out of range: must be finite and > 0 [s]")
    if dt > duration:
        raise ValueError(f"--dt {dt:g} is out of range: must be at most --duration {duration:g} [s]")
    steps = int(round(duration / dt))
    if steps > 1_000_000:
        raise ValueError(f"--duration / --dt = {steps} steps is out of range: at most 1000000 activation samples")
    lengths = np.linalg.norm(np.asarray(insertions, float) - np.asarray(origins, float), axis=1)
    times = np.arange(steps + 1) * dt
    held = np.broadcast_to(lengths, (times.size, lengths.size))
    batch = controller.run(times, np.ascontiguousarray(held), np.zeros(held.shape))
    return times, batch.activation


def _attach(args):
    """ephc attach: the controller for an LS-DYNA model's own *MAT_MUSCLE muscles (docs/attach.md)."""
    from .export.lsdyna import attach, check_ids, read_muscles, read_open_loop, read_posture, read_target_lengths

    table = read_muscles(args.model, units=args.units, grouping=args.grouping, include_paths=args.include_path or ())
    open_loop = read_open_loop(args.open_loop_file, table) if args.open_loop_file else args.open_loop
    result = attach(
        table,
        args.out,
        route=args.route,
        target_length=read_target_lengths(args.targets, table) if args.targets else None,
        posture=read_posture(args.posture, table) if args.posture else None,
        open_loop=open_loop,
        kp=args.kp,
        kd=args.kd,
        delay=args.delay,
        delay_stages=args.delay_stages,
        id_offset=args.id_offset,
        umat=args.umat,
    )
    print(table.summary())
    print(result.summary())
    if args.check:
        problems = check_ids(result.main, include_paths=args.include_path or ())
        for problem in problems:
            print(f"  id check: {problem}")
        print(f"  id check: {len(problems)} problem(s) in {result.main} and its includes")
    return 0


# ------------------------------------------------------------------ ephc run <scenario>
def _corridor_options(items, option):
    """CHANNEL=FILE pairs of --corridor / --reference -> {channel: path}."""
    out = {}
    for item in items or []:
        channel, sep, path = item.partition("=")
        if not sep or not path:
            raise ValueError(f"{option} {item!r}: expected CHANNEL=FILE with CHANNEL one of head_x, head_y, t5_x, t5_y")
        out[channel] = path
    return out


def _print_paths(paths):
    for path in paths:
        print(f"  wrote            {path}")


def _progress(args):
    """The scenario functions' ``progress=`` for the command's --quiet: a bar on a terminal, else a line
    per stage on stderr."""
    return None if args.quiet else True


def _refuse_with_passive(args, fields):
    """An options field that only acts with feedback, given together with --passive, is an error."""
    given = [f for f in fields if f in vars(args)]
    if args.passive and given:
        typed = vars(args).get(_TYPED, {})
        flags = ", ".join(f"{_flag(f)} {typed.get(f, '')}".strip() for f in given)
        raise ValueError(f"{flags}: only the active run has feedback, so this does not apply with --passive")


def _run_elbow(args):
    from .validation.scenarios import elbow as scenario
    from .validation.scenarios import save

    options = options_from_args(args, scenario.ElbowFlexionOptions)
    result = scenario.elbow_flexion(options, progress=_progress(args))
    print(scenario.format_summary(result))
    _print_paths(save(result, args.out, plots=not args.no_plot))
    problems = list(result.problems)
    if args.study:
        study = scenario.elbow_flexion_study(options=options, progress=_progress(args))
        print(
            "  study: movement time [ms], rows co-contraction "
            + ", ".join(f"{c:g}" for c in study.co_contractions)
            + "; columns kp "
            + ", ".join(f"{k:g}" for k in study.gains)
        )
        for row in study.movement_time:
            print("    " + "  ".join(f"{1000 * v:7.1f}" for v in row))
        _print_paths(save(study, args.out))
    return problems


def _run_ehtm(args):
    from .validation.scenarios import elbow as scenario
    from .validation.scenarios import save

    result = scenario.ehtm_arm_v2_run(options_from_args(args, scenario.EHTMArmOptions), progress=_progress(args))
    print(scenario.format_summary(result))
    _print_paths(save(result, args.out, plots=not args.no_plot))
    return list(result.problems)


#: The occupant's options that act only on the active run's feedback.
_OCCUPANT_FEEDBACK = ("kp", "kd", "delay", "target_fraction", "selection_level", "reversal")


def _run_occupant(args):
    from .validation.scenarios import occupant as scenario
    from .validation.scenarios import save

    name = args.scenario.replace("-", "_")
    _refuse_with_passive(args, _OCCUPANT_FEEDBACK)
    options = options_from_args(args, scenario.ManoeuvreOptions, exclude=("active",))
    corridors = _corridor_options(args.corridor, "--corridor")
    references = _corridor_options(args.reference, "--reference")
    if args.passive:
        result = getattr(scenario, name)(
            dataclasses.replace(options, active=False),
            pulse=args.pulse,
            corridors=corridors,
            references=references,
            progress=_progress(args),
        )
        runs = [result]
        written = save(result, args.out, corridors=corridors, references=references, plots=not args.no_plot)
    else:
        passive, active, _ = scenario.passive_and_active(
            name,
            pulse=args.pulse,
            corridors=corridors,
            references=references,
            options=options,
            progress=_progress(args),
        )
        runs = [passive, active]
        written = save(runs, args.out, corridors=corridors, references=references, plots=not args.no_plot)
    print(scenario.format_summary(runs))
    _print_paths(written)
    return [p for r in runs for p in r.problems]


def _run_nbdl(args):
    from .validation.scenarios import nbdl

    _refuse_with_passive(args, ("kp", "kd", "delay"))
    options = options_from_args(args, nbdl.NBDLOptions, exclude=("active",))
    text, files = nbdl.run_command(
        args.t1_accel,
        args.t1_disp,
        args.response_dir,
        args.passive,
        args.out,
        plots=not args.no_plot,
        t1_rotation=args.t1_rotation,
        t1_z=args.t1_z,
        subjects_dir=args.subjects_dir,
        window=nbdl.PRIMARY_WINDOW if args.window is None else tuple(args.window),
        response_frame=args.response_frame,
        options=options,
        progress=_progress(args),
    )
    print(text)
    _print_paths(files)
    return [line.strip() for line in text.splitlines() if line.strip().startswith("problem:")]


def _run(args):
    """Runs a scenario with its warnings collected: exit status 1 if its checks found problems."""
    import warnings

    from .validation.scenarios.checks import ScenarioWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        problems = args.scenario_run(args)
    checked = []
    for warning in caught:
        if issubclass(warning.category, ScenarioWarning):
            checked.append(str(warning.message))
        else:
            warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)
    if checked and not problems:  # a summary that lists no problems (e.g. the NBDL study's table)
        for message in dict.fromkeys(checked):
            print(f"  problem: {message}", file=sys.stderr)
        problems = checked
    if problems:
        print(
            f"ephc run {args.scenario}: {len(problems)} problem(s), listed above: the results were written "
            "but should not be trusted as they are",
            file=sys.stderr,
        )
        return 1
    return 0


def _add_run_arguments(run):
    """``ephc run <scenario>``: one subcommand per scenario, its options from its options dataclass."""
    from .validation.scenarios import EHTMArmOptions, ElbowFlexionOptions, ManoeuvreOptions, NBDLOptions

    scenarios = run.add_subparsers(dest="scenario", required=True, metavar="SCENARIO")

    def scenario(name, help_text, runner, out, options, exclude=()):
        sub = scenarios.add_parser(
            name,
            help=help_text,
            description=help_text
            + ". Exit status 0: done; 1: done, but the run's checks found problems (printed); 2: an error.",
        )
        add_options_arguments(sub, options, exclude=exclude, group=f"scenario options ({options.__name__})")
        common = sub.add_argument_group("output")
        common.add_argument("--out", default=out, help=f"folder for the results and figures (default ./{out})")
        common.add_argument("--no-plot", action="store_true", help="write the results without the figures")
        common.add_argument(
            "--quiet", action="store_true", help="no progress (a bar on a terminal, else one line per stage on stderr)"
        )
        sub.set_defaults(run=_run, scenario_run=runner)
        return sub

    elbow = scenario(
        "elbow-flexion",
        "elbow flexion 45 -> 145 deg by an equilibrium-point switch (paper Fig. 3-5; docs/elbow_flexion.md)",
        _run_elbow,
        "ephc_elbow_output",
        ElbowFlexionOptions,
    )
    elbow.add_argument(
        "--study", action="store_true", help="also run the co-contraction x kp study (the other options as given)"
    )
    scenario(
        "ehtm-arm",
        "the EHTM v2.0 example deck's arm with MAT_156 muscles (docs/arm_model.md)",
        _run_ehtm,
        "ephc_ehtm_arm_output",
        EHTMArmOptions,
    )
    for name in ("braking", "lane-change", "combined"):
        sub = scenario(
            name,
            f"the seated occupant's {name.replace('-', ' ')} manoeuvre, passive and active "
            "(docs/occupant_scenarios.md)",
            _run_occupant,
            f"ephc_{name.replace('-', '_')}_output",
            ManoeuvreOptions,
            exclude=("active",),
        )
        extra = sub.add_argument_group("inputs")
        extra.add_argument(
            "--passive",
            action="store_true",
            help="the passive run only (the feedback options --kp, --kd, --delay, --target-fraction, "
            "--selection-level, --reversal are then errors)",
        )
        extra.add_argument(
            "--pulse",
            default=None,
            help="a pulse CSV (time [s], a_x [, a_y, a_z] [m/s^2], vehicle frame) instead of the default pulse",
        )
        extra.add_argument(
            "--corridor",
            action="append",
            metavar="CHANNEL=FILE",
            help="a corridor file (time [s], lower, upper [mm]) for a channel (head_x, head_y, t5_x, t5_y); repeatable",
        )
        extra.add_argument(
            "--reference",
            action="append",
            metavar="CHANNEL=FILE",
            help="a reference signal (time [s], value [mm]) rated by ISO/TS 18571; repeatable",
        )
    nbdl = scenario(
        "nbdl-frontal",
        "the head-neck in the NBDL 15 g frontal sled tests, passive and active (docs/nbdl_frontal.md)",
        _run_nbdl,
        "ephc_nbdl_output",
        NBDLOptions,
        exclude=("active",),
    )
    extra = nbdl.add_argument_group("inputs (default: the four shipped subjects, rated against their average)")
    extra.add_argument(
        "--passive", action="store_true", help="the passive model only (--kp, --kd, --delay are then errors)"
    )
    extra.add_argument("--t1-accel", help="T1 x acceleration CSV (time [ms], [g]); default: the shipped subjects")
    extra.add_argument("--t1-disp", help="T1 x displacement relative to the sled CSV (time [ms], [mm]; stick figures)")
    extra.add_argument(
        "--t1-rotation", help="T1 rotation about y CSV (time [ms], [deg], flexion positive); T1 then turns with it"
    )
    extra.add_argument("--t1-z", help="T1 vertical displacement CSV (time [ms], [mm], up positive)")
    extra.add_argument(
        "--response-dir",
        help="a folder with one Head_XDisp, Head_ZDisp, Head_YrotDisp CSV (and optionally Head_XAccel, "
        "Head_ZAccel, Head_YrotAccel) to rate against",
    )
    extra.add_argument(
        "--response-frame",
        choices=["T1", "sled"],
        default="T1",
        help="frame of the --response-dir head x, z files: T1 (relative to T1, the NBDL files', default) or "
        "sled (relative to the sled; needs --t1-disp and --t1-z)",
    )
    extra.add_argument(
        "--window",
        nargs=2,
        type=float,
        metavar=("START", "END"),
        default=None,
        help="primary rating window [ms] (default 0 200, the records' consistent window); the full record is "
        "rated beside it",
    )
    extra.add_argument(
        "--subjects-dir",
        help="a folder of tests (<prefix>__<test>.csv: T1_XAccel, T1_XDisp, Head_XDisp, Head_ZDisp, "
        "Head_YrotDisp, optionally T1_YrotDisp, T1_ZDisp, T1_ZAccel, Head_XAccel, Head_ZAccel, Head_YrotAccel), "
        "each run and rated against the folder's ARCGen average",
    )


def _bench(args):
    from .bench import run_from_args

    return run_from_args(args)


def main(argv=None):
    """Entry point of the ``ephc`` command; returns the exit status."""
    parser = argparse.ArgumentParser(prog="ephc", description="Equilibrium-point hybrid muscle controller.")
    parser.add_argument("--version", action="version", version=f"ephc {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run a 370-muscle controller through a synthetic posture change")
    demo.add_argument("--muscles", type=int, default=370, help="number of muscles (default 370)")
    demo.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (default 1)")
    demo.add_argument("--dt", type=float, default=1e-4, help="time step [s] (default 1e-4)")
    demo.add_argument("--out", default="ephc_demo_output", help="folder for the plot (default ./ephc_demo_output)")
    demo.add_argument("--no-plot", action="store_true", help="skip the plot")
    demo.add_argument("--quiet", action="store_true", help="no progress line (it is only shown on a terminal)")
    demo.set_defaults(run=_demo)
    export = commands.add_parser("export", help="write LS-DYNA-side files from a model file (docs/model_file.md)")
    targets = export.add_subparsers(dest="target", required=True)
    user = targets.add_parser("user-subroutine", help="one self-contained C99 user-subroutine file")
    user.add_argument("model", help="model file (TOML, SI units)")
    user.add_argument("-o", "--output", required=True, help="the .c file to write")
    user.add_argument("--units", default="mm-ms-kg-kN", help="units of the file: SI, mm-ms-kg-kN (default) or mm-s-t-N")
    user.set_defaults(run=_export_user_subroutine)
    deck = targets.add_parser("keyword-deck", help="an LS-DYNA keyword deck (needs origin/insertion per muscle)")
    deck.add_argument("model", help="model file (TOML, SI units)")
    deck.add_argument("-o", "--output", required=True, help="the .k file to write")
    deck.add_argument(
        "--alm",
        choices=["functions", "curves"],
        default="functions",
        help="activation route: functions (default: the keyword-only controller, *DEFINE_FUNCTION, needs "
        "nothing else) or curves (activation curves from a run of the controller with every muscle held "
        "at its deck length for --duration s at --dt s)",
    )
    deck.add_argument("--units", default="mm-ms-kg-kN", help="units of the deck (default mm-ms-kg-kN)")
    deck.add_argument(
        "--delay-stages", type=int, default=8, help="functions route: lag stages per neural delay (default 8)"
    )
    deck.add_argument("--duration", type=float, default=1.0, help="curves route: the run's time [s] (default 1)")
    deck.add_argument("--dt", type=float, default=1e-3, help="curves route: its step [s] (default 1e-3)")
    deck.set_defaults(run=_export_keyword_deck)
    attach = commands.add_parser(
        "attach",
        help="make an LS-DYNA model's own *MAT_MUSCLE muscles active: the controller include and a "
        "patched copy of the model (docs/attach.md)",
    )
    attach.add_argument("model", help="the model's main keyword file (.k); *INCLUDEs are followed")
    attach.add_argument(
        "--route",
        choices=["functions", "user-subroutine"],
        default="functions",
        help="keyword-only controller (default) or the user-subroutine C file",
    )
    attach.add_argument("--out", required=True, help="folder for the written files (the model is not changed)")
    attach.add_argument(
        "--units", default=None, help="the deck's units when it has no *CONTROL_UNITS: SI, mm-ms-kg-kN or mm-s-t-N"
    )
    attach.add_argument(
        "--grouping", choices=["part", "chain", "element"], default="part", help="what is one muscle (default: a part)"
    )
    attach.add_argument(
        "--include-path", action="append", help="another folder to search for included files; repeatable"
    )
    attach.add_argument(
        "--targets", help="CSV name,target_length (the deck's length unit); default: hold the initial posture"
    )
    attach.add_argument(
        "--posture", help="CSV node_id,dx,dy,dz (the deck's length unit): targets = the lengths in that posture"
    )
    attach.add_argument(
        "--open-loop", type=float, default=0.0, help="open-loop stimulation of every muscle (default 0)"
    )
    attach.add_argument("--open-loop-file", help="CSV name,open_loop: per muscle (others 0)")
    attach.add_argument("--kp", type=float, default=3.0, help="proportional gain (default 3)")
    attach.add_argument("--kd", type=float, default=0.1, help="derivative gain [s] (default 0.1)")
    attach.add_argument("--delay", type=float, default=0.025, help="neural delay [s] (default 0.025)")
    attach.add_argument("--delay-stages", type=int, default=8, help="functions route: lag stages per delay (default 8)")
    attach.add_argument(
        "--id-offset", type=int, default=None, help="new ids start above this (default: above the deck's)"
    )
    attach.add_argument(
        "--umat", type=int, default=41, help="user-subroutine route: the user material number MT (41-50)"
    )
    attach.add_argument("--check", action="store_true", help="then cross-check every id of the patched model")
    attach.set_defaults(run=_attach)
    run = commands.add_parser(
        "run",
        help="run a validation scenario: elbow-flexion, ehtm-arm (the arm), braking, lane-change, combined "
        "(the seated occupant), nbdl-frontal (the head-neck); `ephc run SCENARIO --help` lists its options",
    )
    _add_run_arguments(run)
    from .bench import add_arguments as add_bench_arguments

    bench = commands.add_parser(
        "bench",
        help="run the benchmarks (C++, Python, NumPy reference, MuJoCo); "
        "writes a JSON report, docs/benchmarks.md and a plot",
    )
    add_bench_arguments(bench).set_defaults(run=_bench)
    from .study.cli import add_arguments as add_study_arguments

    add_study_arguments(commands)
    from . import docs_values

    docs = commands.add_parser(
        "docs",
        help="regenerate every scenario number the docs quote (docs/scenario_values.json, the marked "
        "numbers in docs/*.md and the NBDL ratings table; --all adds the occupant time-step table) from the "
        "scenario runs; --check only compares",
        description=docs_values.__doc__.split("\n\n")[0],
    )
    docs_values.add_arguments(docs)
    docs.set_defaults(run=docs_values.main_from_args)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError) as error:
        print(f"ephc {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
