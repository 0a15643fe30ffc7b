"""The version flows from pyproject.toml into the C++ core and the package."""

import pathlib
import re
from importlib import metadata

import ephc


def test_version_matches_pyproject_and_metadata():
    pyproject = pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml"
    declared = re.search(r'^version = "([^"]+)"', pyproject.read_text(), re.M).group(1)
    assert ephc.__version__ == ephc._core.__version__ == declared == metadata.version("ephc")
