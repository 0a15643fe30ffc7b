"""The seated occupant in its seat and its manoeuvres (ephc.validation.models.occupant, ephc.validation.scenarios.occupant).

One occupant and one passive + active run per manoeuvre are shared by the module (building, settling and
the six runs take ~15 s on two shared cores: the acceptance checks are about the full manoeuvres)."""

import ephc.multibody as mb
import numpy as np
import pytest
from ephc.validation import pulses
from ephc.validation.scenarios import occupant as S


@pytest.fixture(scope="module")
def occupant():
    return S.default_occupant()


@pytest.fixture(scope="module")
def runs(occupant):
    out = {}
    for name in ("braking", "lane_change", "combined"):
        passive, active, _ = S.passive_and_active(name, occupant=occupant)
        out[name] = (passive, active)
    return out


@pytest.mark.slow
def test_occupant_structure(occupant):
    occ = occupant
    assert occ.n_muscles == 210 + 72
    assert occ.model.n_dof == 6 + 6 + 6  # free pelvis, two lumbar ball joints, two neck joints
    assert occ.model.n_belts == 2 and occ.model.n_contacts == 14
    assert occ.model.gravity[2] == pytest.approx(-9.81)
    names = occ.muscle_names
    assert names[0] == "Ps_L1_VB_r" and len(set(names)) == len(names)
    # no muscle acts on the free joint: every muscle connects two occupant bodies
    arms = occ.model.moment_arms(occ.q0)
    assert np.max(np.abs(arms[:, :6])) < 1e-12


def test_settled_posture_rests_on_the_seat(occupant):
    occ = occupant
    depths = occ.model.contact_depths(occ.q0)
    forces = occ.model.contact_forces(occ.q0, np.zeros(occ.model.n_dof))
    total = forces.sum(axis=0)
    mass = sum(b.mass for b in occ.model.bodies)
    # the seat carries the weight (the belt is slack at rest): vertical support = m g within 2 %
    assert total[2] == pytest.approx(mass * 9.81, rel=0.02)
    pan = [i for i, s in enumerate(occ.seat["spheres"]) if s["surface"] == "pan"]
    assert np.all(depths[pan][:2] > 0.0)  # on the ischia
    assert np.all(occ.model.belt_tensions(occ.q0, np.zeros(occ.model.n_dof)) == 0.0)


def test_feedforward_balances_the_settled_posture(occupant):
    ff = occupant.feedforward
    assert np.max(np.abs(ff.residual)) <= 1e-9 * np.max(ff.torque_scale)
    assert np.all(ff.activation >= 0.02 - 1e-12) and np.all(ff.activation <= 0.95)


@pytest.mark.slow
def test_sitting_still_without_a_pulse(occupant):
    """The acceptance check: head drift < 5 mm over 1 s with the feedforward alone, gravity on, no pulse."""
    occ = occupant
    ctrl = occ.controller()
    ctrl.set_target_length(occ.lengths0)
    ctrl.set_open_loop(occ.feedforward.stimulation)
    ctrl.set_feedback_on(np.full(occ.n_muscles, 1e9))
    run = mb.simulate(occ.model, ctrl, occ.q0, dt=S.DEFAULTS["dt"], n_steps=2000, record_every=20)
    drift = np.linalg.norm(run.markers[:, occ.markers["head"]] - run.markers[0, occ.markers["head"]], axis=1)
    assert run.time[-1] == pytest.approx(1.0)
    assert np.max(drift) * 1000 < 5.0
    # and it is the design that holds it: without the open loop the occupant slumps by centimetres
    ctrl = occ.controller()
    ctrl.set_target_length(occ.lengths0)
    ctrl.set_feedback_on(np.full(occ.n_muscles, 1e9))
    slump = mb.simulate(occ.model, ctrl, occ.q0, dt=S.DEFAULTS["dt"], n_steps=2000, record_every=50)
    moved = np.linalg.norm(slump.markers[:, occ.markers["head"]] - slump.markers[0, occ.markers["head"]], axis=1)
    assert np.max(moved) * 1000 > 10.0 and np.max(moved) > 5 * np.max(drift)


def _peak(result, channel):
    return float(np.max(np.abs(result.channel(channel))))


@pytest.mark.slow
def test_braking_active_is_smaller_than_passive_and_plausible(runs):
    passive, active = runs["braking"]
    for ch in ("head_x", "t5_x"):
        assert active.summary[f"{ch}_max"] < passive.summary[f"{ch}_max"]
    lo, hi = S.PLAUSIBILITY["braking"]["head_x"]
    assert lo <= active.summary["head_x_max"] <= hi  # 97 +/- 47 mm
    lo, hi = S.PLAUSIBILITY["braking"]["t5_x"]
    assert lo <= active.summary["t5_x_max"] <= hi  # 55 +/- 26 mm
    assert passive.summary["head_x_max"] > S.PLAUSIBILITY["braking"]["head_x"][1]  # the passive one moves too far
    # the feedback starts at t10 of the pulse, the targets of the most-lengthened muscles at 85 %
    assert active.feedback_on == pytest.approx(active.pulse.t10)
    k = np.searchsorted(active.time, active.feedback_on + 0.01)
    chosen = active.targeted[0]
    assert 0 < chosen.sum() < len(chosen)
    np.testing.assert_allclose(active.target_length[k, chosen] / active.target_length[0, chosen], 0.85)
    np.testing.assert_allclose(active.target_length[k, ~chosen], active.target_length[0, ~chosen])


@pytest.mark.slow
def test_lane_change_active_is_smaller_than_passive(runs):
    passive, active = runs["lane_change"]
    for ch in ("head_y", "t5_y"):
        assert _peak(active, ch) < _peak(passive, ch)
    # both directions are reached and the targets are reversed at the sign change
    assert passive.summary["head_y_min"] < -50 and passive.summary["head_y_max"] > 50
    assert len(active.window_starts) == 2
    assert active.window_starts[1] == pytest.approx(active.pulse.sign_change_time)
    assert active.feedback_on == 0.0
    first, second = active.targeted
    assert first.sum() > 0 and second.sum() > 0 and not np.array_equal(first, second)
    # the left-right mirror of the first selection is mostly in the second one
    mirrored = first[S.mirror_muscles(active.muscle_names)]
    assert np.sum(mirrored & second) > 0.5 * min(mirrored.sum(), second.sum())


@pytest.mark.slow
def test_combined_runs_and_is_consistent_with_its_parts(runs):
    passive_c, active_c = runs["combined"]
    _, active_b = runs["braking"]
    _, active_l = runs["lane_change"]
    for r in (passive_c, active_c):
        assert np.all(np.isfinite(r.head_x)) and np.all(np.isfinite(r.t5_y))
    for ch in ("head_x", "head_y", "t5_x", "t5_y"):
        assert _peak(active_c, ch) < _peak(passive_c, ch)
    # measured coupling (docs/occupant_scenarios.md): forward T5 within 25 mm of braking's, head forward
    # within 25 mm; lateral peaks below the pure lane change's (braking presses the occupant into the belt)
    assert abs(active_c.summary["t5_x_max"] - active_b.summary["t5_x_max"]) < 25.0
    assert abs(active_c.summary["head_x_max"] - active_b.summary["head_x_max"]) < 25.0
    assert _peak(active_c, "head_y") < _peak(active_l, "head_y") + 10.0


@pytest.mark.slow
def test_results_are_relative_to_the_start_in_mm(runs, occupant):
    passive, _ = runs["braking"]
    assert passive.head_x[0] == 0.0 and passive.t5_y[0] == 0.0
    k = len(passive.time) // 2
    head = occupant.markers["head"]
    assert passive.head_x[k] == pytest.approx(1000 * (passive.markers[k, head, 0] - passive.markers[0, head, 0]))
    assert passive.muscle_length.shape == (len(passive.time), occupant.n_muscles)
    assert abs(passive.time[-1] - passive.pulse.time[-1]) <= S.DEFAULTS["dt"] * S.DEFAULTS["record_every"]


def test_user_pulse_file_and_corridor_scoring(tmp_path, occupant):
    pulse = pulses.braking()
    path = tmp_path / "pulse.csv"
    np.savetxt(
        path, np.column_stack([pulse.time, pulse.acceleration[:, 0]]), delimiter=",", header="time,ax", comments=""
    )
    corridor = tmp_path / "head_x.csv"
    t = np.linspace(0.0, 0.3, 7)
    np.savetxt(
        corridor, np.column_stack([t, -5.0 + 0 * t, 5.0 + 0 * t]), delimiter=",", header="time,lower,upper", comments=""
    )
    result = S.braking(
        active=False, pulse=str(path), occupant=occupant, duration=0.3, corridors={"head_x": str(corridor)}
    )
    assert result.pulse.peak == pytest.approx(pulse.peak)
    inside = result.scores["head_x"].fraction_inside
    by_hand = np.mean(np.abs(np.interp(result.time, result.time, result.head_x)) <= 5.0)
    assert inside == pytest.approx(by_hand, abs=1e-12)
    assert 0.0 < inside <= 1.0


@pytest.mark.slow
def test_plots_and_summary_are_written(tmp_path, runs, occupant):
    passive, active = runs["braking"]
    paths = S.plot_manoeuvre([passive, active], str(tmp_path), occupant)
    names = sorted(p.rsplit("/", 1)[1] for p in paths)
    assert "braking_head_x.png" in names and "braking_active_sticks.png" in names
    table = (tmp_path / "braking_summary.md").read_text()
    assert "braking active" in table and "head_x_plausible" in table


@pytest.mark.slow
def test_figures_draw_the_ranges_the_summary_checks(runs, occupant):
    """Braking's head_x and t5_x figures draw S.PLAUSIBILITY's ranges (the ones summary_rows checks) as
    bands with exactly those limits; channels and manoeuvres without a checked range draw none; the stick
    figures of the lane change (lateral motion) have a front view, labelled without overlaps."""
    import matplotlib.pyplot as plt

    for name in ("braking", "lane_change"):
        figures = S.manoeuvre_figures(runs[name], occupant)
        try:
            rows = S.summary_rows(runs[name])
            for channel in S.CHANNELS:
                ax = figures[f"{name}_{channel}.png"].axes[0]
                checked = S.PLAUSIBILITY.get(name, {}).get(channel)
                assert (f"{channel}_plausible" in rows[0]) == (checked is not None)
                if checked is None:
                    assert len(ax.patches) == 0
                    continue
                (band,) = ax.patches
                path = band.get_patch_transform().transform(band.get_path().vertices)
                assert (path[:, 1].min(), path[:, 1].max()) == checked
                assert band.get_label() == f"published range of the peak ({S.PLAUSIBILITY_SOURCE})"
                assert [line.get_label() for line in ax.lines] == ["passive", "active"]
            if name == "lane_change":
                sticks = figures["lane_change_active_sticks.png"]
                assert [ax.get_title() for ax in sticks.axes] == ["side view (x-z)", "front view (y-z)"]
                renderer = sticks.canvas.get_renderer()
                for ax in sticks.axes:
                    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
                    assert len(boxes) == 7
                    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
        finally:
            for figure in figures.values():
                plt.close(figure)


@pytest.mark.slow
def test_pretensioned_belt_is_tensioned_in_the_settled_posture_and_the_occupant_sits_still():
    from ephc.validation.models.occupant import seated_occupant

    occ = seated_occupant(belt="pretension", belt_pretension=50.0)
    tension = occ.model.belt_tensions(occ.q0, np.zeros(occ.model.n_dof))
    assert tension[0] > 10.0  # the shoulder belt holds after settling again
    assert np.max(np.abs(occ.feedforward.residual)) <= 1e-9 * np.max(occ.feedforward.torque_scale)
    ctrl = occ.controller()
    ctrl.set_target_length(occ.lengths0)
    ctrl.set_open_loop(occ.feedforward.stimulation)
    ctrl.set_feedback_on(np.full(occ.n_muscles, 1e9))
    run = mb.simulate(occ.model, ctrl, occ.q0, dt=S.DEFAULTS["dt"], n_steps=2000, record_every=50)
    drift = np.linalg.norm(run.markers[:, occ.markers["head"]] - run.markers[0, occ.markers["head"]], axis=1)
    assert np.max(drift) * 1000 < 5.0


@pytest.mark.slow
def test_cli_passive_run_saves_its_files(tmp_path, capsys, runs):
    """`ephc run braking --passive --out DIR`: the passive run's summary (the peaks of the same run) and
    the files save() writes."""
    from ephc import cli

    assert cli.main(["run", "braking", "--passive", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    passive, _ = runs["braking"]
    assert f"{passive.summary['head_x_max']:11.1f}" in text and "wrote" in text
    for name in (
        "braking_passive_summary.txt",
        "braking_head_x.png",
        "braking_passive_sticks.png",
        "braking_summary.md",
    ):
        assert (tmp_path / name).stat().st_size > 100, name
