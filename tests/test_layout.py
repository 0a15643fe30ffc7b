"""The package's layers (docs/architecture.md): lazy submodules, the old import paths
that warn for one release, and no import from a lower layer into a higher one."""

import ast
import pathlib
import subprocess
import sys

import ephc
import pytest

PACKAGE = pathlib.Path(ephc.__file__).resolve().parent

# Layer of each top-level module or subpackage of ephc; a module may import its own
# layer and those with a smaller number, never a larger one.
LAYER = {
    "_constructors": 0,
    "_core": 0,
    "_deprecated": 0,
    "_repr": 0,
    "c_api": 0,
    "controller": 0,
    "curves": 0,
    "reference": 0,
    "model_file": 0,
    "export": 1,
    "multibody": 1,
    # the MuJoCo plugin: beside export and multibody, which never import it (it may import them)
    "mujoco": 1.5,
    "validation": 2,
    # studies of the validation scenarios (Optuna + Dask)
    "study": 3,
    # entry points: may use everything
    "demo": 3,
    "cli": 3,
    "docs_values": 3,
    "bench": 3,
    "__main__": 3,
}
# The deprecated aliases at the old paths (ephc._deprecated) import what they alias.
ALIASES = {"models", "scenarios", "pulses", "signals", "scoring", "design"}


def _run(code):
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_bare_import_reaches_every_layer():
    out = _run(
        "import ephc\n"
        "print(ephc.export.write_user_subroutine.__module__, ephc.export.to_mjcf.__module__)\n"
        "print(ephc.multibody.Model.__module__, ephc.validation.scenarios.elbow_flexion.__module__)\n"
        "print(ephc.validation.models.kistemaker_arm.__module__, ephc.validation.pulses.braking.__module__)\n"
    )
    assert out.split() == [
        "ephc.export.user_subroutine",
        "ephc.export.mjcf",
        "ephc.multibody",
        "ephc.validation.scenarios.elbow",
        "ephc.validation.models.arm",
        "ephc.validation.pulses",
    ]


def test_import_ephc_loads_no_study_code():
    """`import ephc` loads the core only: no validation, exporter or multibody module, no SciPy or matplotlib."""
    out = _run(
        "import sys, ephc\n"
        "heavy = [m for m in sys.modules if m.startswith(('ephc.validation', 'ephc.export', 'ephc.multibody',"
        " 'scipy', 'matplotlib'))]\n"
        "print(len(heavy), heavy)\n"
    )
    assert out.startswith("0 "), out


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'no_such_module'"):
        _ = ephc.no_such_module
    with pytest.raises(AttributeError, match="no attribute 'no_such_module'"):
        _ = ephc.validation.no_such_module


@pytest.mark.parametrize(
    ("old", "new", "name"),
    [
        ("ephc.models", "ephc.validation.models", "ArmModel"),
        ("ephc.models.arm", "ephc.validation.models.arm", "kistemaker_arm"),
        ("ephc.models.head_neck", "ephc.validation.models.head_neck", "add_head_neck"),
        ("ephc.scenarios", "ephc.validation.scenarios", "elbow_flexion"),
        ("ephc.scenarios.nbdl", "ephc.validation.scenarios.nbdl", "nbdl_frontal"),
        ("ephc.pulses", "ephc.validation.pulses", "braking"),
        ("ephc.signals", "ephc.validation.signals", "load_signal"),
        ("ephc.scoring", "ephc.validation.scoring", "iso18571"),
        ("ephc.design", "ephc.validation.design", "feedforward"),
    ],
)
def test_old_import_paths_warn_and_alias_the_new_modules(old, new, name):
    """In a fresh interpreter (the alias warns once per process): `from old import name`
    warns with both paths and gives the very object of the new path."""
    out = _run(
        "import warnings\n"
        "warnings.simplefilter('error')\n"
        "try:\n"
        f"    from {old} import {name}\n"
        "except DeprecationWarning as w:\n"
        "    print('warned:', w)\n"
        "warnings.simplefilter('ignore')\n"
        f"from {old} import {name} as via_old\n"
        f"import importlib; new = importlib.import_module('{new}')\n"
        f"print(via_old is getattr(new, '{name}'))\n"
    )
    root = old.split(".")[0] + "." + old.split(".")[1]
    assert f"warned: {root} moved to ephc.validation.{old.split('.')[1]}" in out, out
    assert out.strip().endswith("True"), out


def test_old_attribute_paths_warn():
    out = _run(
        "import warnings, ephc, ephc.multibody\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    f = ephc.multibody.to_mjcf\n"
        "    p = ephc.pulses\n"
        "print(f.__module__, p.__name__)\n"
        "print([str(w.message) for w in caught if w.category is DeprecationWarning])\n"
    )
    assert "ephc.export.mjcf ephc.validation.pulses" in out
    assert "ephc.multibody.to_mjcf moved to ephc.export.to_mjcf" in out
    assert "ephc.pulses moved to ephc.validation.pulses" in out


def _imported_ephc_modules(source, rel):
    """Top-level ephc modules that `source` (a file at `rel`, its path parts below the
    package, e.g. ("validation", "models", "arm.py")) imports, absolutely or relatively."""
    tree = ast.parse(source)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "ephc" and len(parts) > 1:
                    found.add(parts[1])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(rel[:-1])[: len(rel) - node.level]
                parts = base + (node.module.split(".") if node.module else [])
                if parts:
                    found.add(parts[0])
                else:  # "from . import x" at the package root
                    found.update(alias.name for alias in node.names)
            elif node.module and node.module.split(".")[0] == "ephc":
                parts = node.module.split(".")
                if len(parts) > 1:
                    found.add(parts[1])
                else:
                    found.update(alias.name for alias in node.names)
    return found


def test_lower_layers_never_import_higher_ones():
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        top = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        if top in ALIASES or top == "__init__":
            continue
        assert top in LAYER, f"{path}: add its layer to LAYER (docs/architecture.md)"
        for imported in _imported_ephc_modules(path.read_text(), path.relative_to(PACKAGE).parts):
            if imported in ("__version__", "__init__") or imported == top:
                continue
            if imported in ALIASES:
                problems.append(f"{path.relative_to(PACKAGE)} imports the deprecated ephc.{imported}")
            elif LAYER.get(imported, 0) > LAYER[top]:
                problems.append(f"{path.relative_to(PACKAGE)} (layer {LAYER[top]}) imports ephc.{imported}")
    assert not problems, "\n".join(problems)


def test_the_layer_check_resolves_relative_imports():
    """The walk above must see a violation written relatively or absolutely."""
    assert _imported_ephc_modules("from .validation import pulses\n", ("controller.py",)) == {"validation"}
    assert _imported_ephc_modules("from ..validation import x\n", ("export", "mjcf.py")) == {"validation"}
    assert _imported_ephc_modules("from ... import multibody\n", ("validation", "models", "arm.py")) == {"multibody"}
    assert _imported_ephc_modules("from .. import design\n", ("validation", "models", "arm.py")) == {"validation"}
    assert _imported_ephc_modules("import ephc.validation.pulses\n", ("cli.py",)) == {"validation"}
    assert _imported_ephc_modules("from ephc import scoring\n", ("cli.py",)) == {"scoring"}
