"""ephc: the equilibrium-point hybrid muscle controller (EPHC) for active human
body models, after Martynenko et al. and Kistemaker et al. (2006).

A C++17/Eigen core advances many Hill-type (LS-DYNA ``*MAT_156``) muscles per
time step: Hatze activation dynamics, a neural delay line, the lambda-PD
feedback on target lengths and the open-loop feedforward. The Python API uses
SI units (m, s, kg, N, Pa). The physics and the step contract are in
``docs/equations.md``; choices the equations leave open are in
``docs/decisions.md``; the layers are drawn in ``docs/architecture.md``.

Layers, each importing only the ones above it:

- this package: the controller and its laws (:class:`Controller`, :class:`Curve`,
  :class:`Mat156`, :class:`HatzeParams`, ...), the C ABI's paths, the NumPy
  reference :mod:`ephc.reference`, model files :mod:`ephc.model_file`;
- :mod:`ephc.export`: user-subroutine C file, LS-DYNA keyword deck, MJCF;
- :mod:`ephc.multibody`: the explicit multibody solver coupled to the controller;
- :mod:`ephc.mujoco`: the ``ephc.muscles`` MuJoCo plugin (needs MuJoCo and a C compiler);
- :mod:`ephc.validation`: models, scenarios, pulses, signals, scoring and design tools;
- :mod:`ephc.study`: sweeps and optimisation of the scenarios (Optuna + Dask, extra ``study``).

Submodules load on first attribute access (``ephc.export.write_user_subroutine``
works after a bare ``import ephc``), so ``import ephc`` stays fast.
"""

import importlib

from . import _constructors, _core
from ._core import (
    Curve,
    DelayLine,
    HatzeParams,
    Mat156,
    StepResult,
    calcium_step,
    hatze_activation,
    hatze_calcium_inverse,
    hatze_rho,
    mat156_stress,
)
from .c_api import c_include_dir, c_library_path
from .controller import BatchResult, Controller

# pybind11's "incompatible constructor arguments" dump -> a TypeError naming the fields and units.
_constructors.install()

#: Package version; the same string is compiled into the C++ core from pyproject.toml.
__version__ = _core.__version__

#: Submodules imported on first attribute access (PEP 562).
SUBMODULES = (
    "bench",
    "cli",
    "curves",
    "demo",
    "export",
    "model_file",
    "multibody",
    "mujoco",
    "reference",
    "study",
    "validation",
)

# Old top-level names of the validation modules (ephc._deprecated): they warn.
_MOVED = ("design", "models", "pulses", "scenarios", "scoring", "signals")

__all__ = [
    "BatchResult",
    "Controller",
    "Curve",
    "DelayLine",
    "HatzeParams",
    "Mat156",
    "StepResult",
    "__version__",
    "c_include_dir",
    "c_library_path",
    "calcium_step",
    "hatze_activation",
    "hatze_calcium_inverse",
    "hatze_rho",
    "mat156_stress",
    *SUBMODULES,
]


def __getattr__(name):
    if name in SUBMODULES or name in _MOVED:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'ephc' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(SUBMODULES))
