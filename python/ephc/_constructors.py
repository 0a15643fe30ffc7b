"""Clear TypeErrors for the compiled classes' constructors.

A call of a pybind11 constructor with missing, unknown or unconvertible arguments raises
pybind11's "incompatible constructor arguments" dump (the full type-annotated signature and
the arguments' reprs). :func:`install` wraps the ``__init__`` of each public class with required
fields so that such a call raises a TypeError that names what is missing or wrong, every
required field with its units and range, and a working example. A call that pybind11 accepts is
not touched (the wrapper only translates pybind11's own TypeError), so keyword construction,
pickling and the errors of the arguments' checks (docs/errors.md) are unchanged.
"""

import functools
import re

from . import _core

__all__ = ["REQUIRED_FIELDS", "install", "signature"]

#: Per class with required constructor fields: field -> units and range, and an example call
#: that works (tests/test_constructors.py checks that the fields are exactly the required ones of
#: the compiled signature and runs each example).
REQUIRED_FIELDS = {
    "Mat156": (
        {
            "pis": "peak isometric stress [Pa], > 0 (the paper: 1e6)",
            "srm": "maximum strain rate [1/s], > 0 (the paper: 5 arm, 2.2 torso and neck)",
        },
        "ephc.Mat156(pis=1e6, srm=5.0)",
    ),
    "Controller": (
        {
            "l_opt": "optimal lengths [m], > 0, a number or one per muscle",
            "area": "cross-sections (PCSA) [m^2], > 0, a number or one per muscle",
            "material": "an ephc.Mat156, or one per muscle",
        },
        "ephc.Controller(l_opt=0.3, area=1e-3, material=ephc.Mat156(pis=1e6, srm=5.0))",
    ),
    "Curve": (
        {
            "x": "abscissae, shape (n_points,), n_points >= 2, strictly increasing",
            "y": "ordinates, shape (n_points,)",
        },
        "ephc.Curve(x=[0.0, 1.0], y=[0.0, 1.0])",
    ),
    "DelayLine": (
        {"delay": "delay per channel [s], shape (n_channels,), finite and >= 0"},
        "ephc.DelayLine(delay=[0.025, 0.025])",
    ),
    "StepResult": (
        {"n_muscles": "number of muscles, an int >= 1 (Controller.step makes one for you)"},
        "ephc.StepResult(n_muscles=2)",
    ),
}


def _split_top_level(text):
    """Split a signature's argument list at the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
    parts.append(text[start:].strip())
    return [p for p in parts if p]


def signature(cls):
    """The compiled constructor's arguments (after ``self``) as [(name, default text or None)].

    Read from pybind11's docstring of ``__init__`` (its first overload), so it follows the binding."""
    doc = (getattr(cls, "_ephc_compiled_init", cls.__init__).__doc__ or "").strip()
    match = re.match(r"__init__\((.*)\) -> None", doc.splitlines()[0] if doc else "")
    if not match:
        raise RuntimeError(f"cannot read the constructor signature of {cls.__name__} from {doc[:80]!r}")
    args = []
    for part in _split_top_level(match.group(1))[1:]:
        head, _, default = part.partition(" = ")
        args.append((head.split(":")[0].strip(), default.strip() if default else None))
    return args


def _explain(cls, public_name, args, kwargs):
    """The message for a call pybind11 rejected: what is missing, unknown or of the wrong type."""
    fields, example = REQUIRED_FIELDS[cls.__name__]
    names = [name for name, _ in signature(cls)]
    given = dict(zip(names, args))
    problems = []
    if len(args) > len(names):
        problems.append(f"{len(args)} positional arguments given, it takes at most {len(names)}")
    unknown = sorted(set(kwargs) - set(names))
    if unknown:
        problems.append(f"unknown keyword(s) {', '.join(unknown)} (it takes {', '.join(names)})")
    twice = sorted(set(kwargs) & set(given))
    if twice:
        problems.append(f"{', '.join(twice)} given both by position and by keyword")
    given.update({k: v for k, v in kwargs.items() if k in names})
    missing = [name for name in fields if name not in given]
    if missing:
        problems.append("missing the required field(s) " + ", ".join(missing))
    if not problems:
        shown = ", ".join(f"{k}: {type(v).__name__}" for k, v in given.items())
        problems.append(f"an argument of the wrong type ({shown})")
    required = "; ".join(f"{name}: {text}" for name, text in fields.items())
    optional = [name for name, default in signature(cls) if default is not None]
    return (
        f"{public_name}(): {'; '.join(problems)}. Required: {required}."
        + (f" Optional (with defaults): {', '.join(optional)}." if optional else "")
        + f" Example: {example}; see help({public_name})."
    )


def _wrap(cls, public_name):
    compiled_init = cls.__init__

    @functools.wraps(compiled_init)
    def __init__(self, *args, **kwargs):
        try:
            compiled_init(self, *args, **kwargs)
        except TypeError as error:
            if "incompatible constructor arguments" not in str(error):
                raise
            raise TypeError(_explain(cls, public_name, args, kwargs)) from None

    cls._ephc_compiled_init = compiled_init
    cls.__init__ = __init__


def install():
    """Wrap the constructors listed in :data:`REQUIRED_FIELDS` (once; later calls do nothing)."""
    for name in REQUIRED_FIELDS:
        cls = getattr(_core, name)
        if not hasattr(cls, "_ephc_compiled_init"):
            _wrap(cls, f"ephc.{name}")
