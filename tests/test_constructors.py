"""The compiled classes' constructors: a call with missing, unknown or mistyped arguments gets a
TypeError naming the required fields with their units and a working example, not pybind11's
"incompatible constructor arguments" dump (ephc/_constructors.py); keyword construction unchanged."""

import pickle

import ephc
import pytest
from ephc import _constructors


def _message(call):
    with pytest.raises(TypeError) as info:
        call()
    text = str(info.value)
    assert "incompatible constructor arguments" not in text
    assert "Invoked with" not in text
    return text


@pytest.mark.parametrize("name", sorted(_constructors.REQUIRED_FIELDS))
def test_table_names_exactly_the_compiled_required_fields(name):
    cls = getattr(ephc._core, name)
    required = [arg for arg, default in _constructors.signature(cls) if default is None]
    assert list(_constructors.REQUIRED_FIELDS[name][0]) == required


@pytest.mark.parametrize("name", sorted(_constructors.REQUIRED_FIELDS))
def test_each_example_constructs(name):
    example = _constructors.REQUIRED_FIELDS[name][1]
    assert isinstance(eval(example, {"ephc": ephc}), getattr(ephc._core, name))


def test_mat156_without_arguments_names_pis_and_srm_with_units():
    text = _message(ephc.Mat156)
    assert text.startswith("ephc.Mat156(): missing the required field(s) pis, srm.")
    assert "pis: peak isometric stress [Pa], > 0" in text
    assert "srm: maximum strain rate [1/s], > 0" in text
    assert "Optional (with defaults): dmp, sfr, svs, svr, ssp, ssm, cer, rate_form." in text
    assert "Example: ephc.Mat156(pis=1e6, srm=5.0)" in text


def test_mat156_missing_one_unknown_keyword_and_wrong_type():
    assert "missing the required field(s) srm." in _message(lambda: ephc.Mat156(pis=1e6))
    assert "unknown keyword(s) foo (it takes pis, srm, dmp," in _message(lambda: ephc.Mat156(1e6, 5.0, foo=1))
    assert "pis given both by position and by keyword" in _message(lambda: ephc.Mat156(1e6, pis=1e6, srm=5.0))
    assert "an argument of the wrong type (pis: str, srm: float)" in _message(lambda: ephc.Mat156(pis="a", srm=5.0))


def test_controller_without_arguments_names_l_opt_area_material():
    text = _message(ephc.Controller)
    assert text.startswith("ephc.Controller(): missing the required field(s) l_opt, area, material.")
    assert "l_opt: optimal lengths [m], > 0" in text
    assert "area: cross-sections (PCSA) [m^2], > 0" in text
    assert "material: an ephc.Mat156, or one per muscle" in text


def test_curve_delay_line_and_step_result_without_arguments():
    assert _message(ephc.Curve).startswith("ephc.Curve(): missing the required field(s) x, y.")
    text = _message(ephc.DelayLine)
    assert text.startswith("ephc.DelayLine(): missing the required field(s) delay.")
    assert "delay per channel [s]" in text
    assert _message(ephc.StepResult).startswith("ephc.StepResult(): missing the required field(s) n_muscles.")


def test_value_errors_and_keyword_construction_unchanged():
    with pytest.raises(ValueError, match=r"pis = -1 is out of range: must be finite and > 0"):
        ephc.Mat156(pis=-1.0, srm=5.0)
    material = ephc.Mat156(pis=1000000, srm=5, dmp=0.1)  # ints convert as before
    assert (material.pis, material.srm, material.dmp) == (1e6, 5.0, 0.1)
    again = pickle.loads(pickle.dumps(material))
    assert (again.pis, again.srm, again.dmp, again.rate_form) == (1e6, 5.0, 0.1, "r17")
    controller = ephc.Controller(l_opt=[0.3, 0.2], area=1e-3, material=material, kp=2.0)
    assert controller.n_muscles == 2
