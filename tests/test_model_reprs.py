"""Compact reprs of the validation models: name, counts and key dimensions in a few hundred
characters, each number the model's own (the dataclasses' generated reprs ran to 4-160 kB)."""

import math

import numpy as np
import pytest
from ephc.validation.models import ehtm_arm_v2, kistemaker_arm
from ephc.validation.scenarios import occupant as S

LIMIT = 400  # characters


@pytest.mark.parametrize("make", [kistemaker_arm, ehtm_arm_v2])
def test_arm_model_repr(make):
    arm = make()
    text = repr(arm)
    assert len(text) < LIMIT
    n_flexors = int(np.count_nonzero(arm.flexors))
    assert text.startswith(f"ArmModel(name={arm.name!r}, n_muscles={arm.n_muscles} ({n_flexors} flexors, ")
    assert f"{arm.n_muscles - n_flexors} extensors)" in text
    low, high = np.degrees(arm.angle_range)
    assert f"elbow range {low:.4g}-{high:.4g} deg" in text
    assert f"initial {math.degrees(arm.initial_angle):.4g} deg" in text
    assert f"forearm_mass={arm.forearm_mass:.4g} kg" in text and f"mode={arm.mode!r}" in text


def test_kistemaker_arm_repr_exact():
    assert repr(kistemaker_arm()) == (
        "ArmModel(name='kistemaker_arm', n_muscles=7 (4 flexors, 3 extensors), forearm_mass=1.65 kg, "
        "elbow range 15-155 deg, initial 45 deg, kp=3, kd=0.3 s, delay=0.025 s, mode='paper')"
    )


@pytest.fixture(scope="module")
def occupant():
    return S.default_occupant()


def test_occupant_and_its_parts_reprs(occupant):
    text = repr(occupant)
    assert len(text) < LIMIT
    n_torso = len(occupant.torso.muscles)
    assert text.startswith(
        f"Occupant(n_muscles={occupant.n_muscles} (torso {n_torso}, neck {occupant.n_muscles - n_torso}), "
        "head_neck='mortensen', seat='contact', belt="
    )
    assert f"model={occupant.model!r}" in text and "settled=True)" in text

    head_neck = repr(occupant.head_neck)
    assert len(head_neck) < LIMIT
    assert head_neck.startswith(f"HeadNeck(prefix='', n_muscles={occupant.head_neck.table.n_muscles}, ")
    assert f"head_mass={occupant.head_neck.head_mass:.4g} kg" in head_neck

    torso = repr(occupant.torso)
    assert len(torso) < LIMIT
    assert torso.startswith(f"TorsoModel(bodies 'pelvis', 'lumbar', 'thorax', n_muscles={n_torso}, ")

    table = occupant.muscle_table
    text = repr(table)
    assert len(text) < LIMIT
    assert text.startswith(f"MuscleTable(n_muscles={table.n_muscles}, names=[{table.names[0]!r}, ..., ")
    assert f"(total {table.max_force.sum():.4g} N)" in text
