"""ephc.validation.scenarios.plotting: excursion plots, stick figures, summary tables."""

import numpy as np
import pytest
from ephc.validation.scenarios import plotting
from ephc.validation.signals import Corridor

T = np.linspace(0.0, 1.5, 151)


def test_excursion_plot_written_and_lines_equal_the_inputs(tmp_path):
    passive, active = 120 * np.sin(2 * T), 80 * np.sin(2 * T)
    band = Corridor(T, 60 * np.sin(2 * T) - 5, 100 * np.sin(2 * T) + 5)
    volunteer = np.column_stack([T[::5], 90 * np.sin(2 * T[::5])])
    fig = plotting.excursion_figure(
        T,
        {"passive": passive, "active": active},
        corridor=band,
        references={"volunteer": volunteer},
        ylabel="head x [mm]",
    )
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.lines] == ["passive", "active", "volunteer"]
    for line, values in zip(ax.lines, (passive, active)):
        x, y = line.get_data()
        np.testing.assert_array_equal(x, T)
        np.testing.assert_array_equal(y, values)
    np.testing.assert_array_equal(np.column_stack(ax.lines[2].get_data()), volunteer)
    # the band's polygon spans lower .. upper
    vertices = ax.collections[0].get_paths()[0].vertices
    assert vertices[:, 1].min() == pytest.approx(band.lower.min()) and vertices[:, 1].max() == pytest.approx(
        band.upper.max()
    )
    assert ax.get_ylabel() == "head x [mm]"
    import matplotlib.pyplot as plt

    plt.close(fig)
    ref_file = tmp_path / "volunteer.csv"
    np.savetxt(ref_file, volunteer, delimiter=",")
    path = plotting.plot_excursions(
        tmp_path / "sub" / "head_x.png",
        T,
        {"passive": passive},
        corridor=band.as_array(),
        references={"volunteer": str(ref_file)},
    )
    with open(path, "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"


def test_excursion_plot_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match=r"signals\['active'\] must have the shape of time \(151,\), got \(150,\)"):
        plotting.plot_excursions(tmp_path / "x.png", T, {"active": T[:-1]})
    with pytest.raises(ValueError, match=r"references\['volunteer'\]: row 2, column 1 \(time\): time must be strictly"):
        plotting.plot_excursions(tmp_path / "x.png", T, {"active": T}, references={"volunteer": [[0, 1], [0, 2]]})
    with pytest.raises(ValueError, match=r"corridor: row 2: lower > upper"):
        plotting.plot_excursions(tmp_path / "x.png", T, {"active": T}, corridor=[[0, 0, 1], [1, 2, 1]])
    assert not (tmp_path / "x.png").exists()


def test_stick_figure_lines_equal_the_points(tmp_path):
    times = [0.0, 0.1, 0.2]
    base = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.2], [0.02, 0.0, 0.45], [0.03, 0.0, 0.6], [0.05, 0.01, 0.75]])
    frames = [base + [0.1 * k, 0.02 * k, 0.0] for k in range(3)]
    fig = plotting.stick_figure(times, frames, labels=["pelvis", "lumbar", "T5", "neck", "head"], scale=1000)
    side, front = fig.axes[:2]  # the chain moves sideways (y by 40 mm): side and front views
    assert [side.get_title(), front.get_title()] == ["side view (x-z)", "front view (y-z)"]
    for k, frame in enumerate(frames):
        np.testing.assert_allclose(np.column_stack(side.lines[k].get_data()), frame[:, [0, 2]] * 1000, rtol=1e-15)
        np.testing.assert_allclose(np.column_stack(front.lines[k].get_data()), frame[:, [1, 2]] * 1000, rtol=1e-15)
    import matplotlib.pyplot as plt

    plt.close(fig)
    path = plotting.stick_figure_sequence(tmp_path / "stick.png", times, np.stack(frames))
    with open(path, "rb") as handle:
        assert handle.read(4) == b"\x89PNG"
    with pytest.raises(ValueError, match=r"points_by_time\[1\] must have shape \(k, 3\)"):
        plotting.stick_figure(times, [base, base[:, :2], base])
    with pytest.raises(ValueError, match="one \\(k, 3\\) array per time: 3 times, 2 frames"):
        plotting.stick_figure(times, frames[:2])


def test_summary_table_text_and_markdown():
    rows = [dict(case="passive", head_x=120.123456, inside=0.5), dict(case="active", head_x=80.0, t5_x=40)]
    text = plotting.summary_table(rows)
    assert text.splitlines() == [
        "case     head_x  inside  t5_x",
        "-------  ------  ------  ----",
        "passive  120.1   0.5",
        "active   80              40",
    ]
    md = plotting.summary_table(rows, markdown=True, digits=6)
    assert md.splitlines() == [
        "| case | head_x | inside | t5_x |",
        "|---|---|---|---|",
        "| passive | 120.123 | 0.5 |  |",
        "| active | 80 |  | 40 |",
    ]
    assert plotting.summary_table([[1, 2.5]], columns=["a", "b"], markdown=True).splitlines()[-1] == "| 1 | 2.5 |"
    with pytest.raises(ValueError, match="row 0 has 1 cells, 2 columns"):
        plotting.summary_table([[1]], columns=["a", "b"])


def _label_boxes(fig, ax):
    """The window boxes of an axes' label texts (leader lines, the empty annotations, left out)."""
    renderer = fig.canvas.get_renderer()
    return {t.get_text(): t.get_window_extent(renderer) for t in ax.texts if t.get_text()}


def test_stick_figure_planar_motion_has_the_side_view_only_and_labels_do_not_overlap():
    """A planar (x-z) motion gets no empty top/front view; labels of points 3 mm apart (the NBDL head CG and
    ear, T1 and T5 of the occupant) are moved apart until their boxes do not overlap."""
    import matplotlib.pyplot as plt

    times = [0.0, 0.1, 0.2]
    base = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.2], [0.02, 0.0, 0.45], [0.022, 0.0, 0.453], [0.03, 0.0, 0.6]])
    frames = [base + [0.1 * k, 0.0, 0.01 * k] for k in range(3)]
    labels = ["pelvis", "lumbar", "T5", "T1", "head"]
    fig = plotting.stick_figure(times, frames, labels=labels, scale=1000)
    assert len(fig.axes) == 1 and fig.axes[0].get_title() == "side view (x-z)"
    boxes = _label_boxes(fig, fig.axes[0])
    assert sorted(boxes) == sorted(labels)
    names = list(boxes)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert not boxes[a].overlaps(boxes[b]), (a, b)
    # each label starts at most a few lines from its point (display units)
    side = fig.axes[0]
    for text in side.texts:
        if text.get_text():
            point = side.transData.transform(text.xy)
            assert abs(boxes[text.get_text()].y0 - point[1]) < 60
    # below LATERAL_FRACTION of the x-z range the sideways motion counts as none
    almost = [f + [0.0, 0.5 * plotting.LATERAL_FRACTION * 0.6 * k / 2, 0.0] for k, f in enumerate(frames)]
    assert len(plotting.stick_figure(times, almost).axes) == 1
    plt.close("all")


def test_coinciding_curves_are_said_so_in_the_legend():
    import matplotlib.pyplot as plt

    passive = 100 * np.sin(2 * T)
    span = passive.max() - passive.min()
    near = passive + 0.004 * span * np.cos(T)  # largest difference 0.4 % of the range
    apart = passive + 0.02 * span  # 2 %
    assert plotting.coinciding({"passive": passive, "active": near}) == {
        "active": ("passive", pytest.approx(0.004 * span / np.ptp(np.concatenate([passive, near])), rel=1e-3))
    }
    assert plotting.coinciding({"passive": passive, "active": apart}) == {}
    fig = plotting.excursion_figure(T, {"passive": passive, "active": near, "other": -passive})
    ax = fig.axes[0]
    assert ax.lines[0].get_label() == "passive" and ax.lines[2].get_label() == "other"
    assert ax.lines[1].get_label().startswith("active (coincides with passive: largest difference 0.")
    assert ax.lines[1].get_label().endswith(" % of the range)") and ax.lines[1].get_linestyle() == "--"
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[1] == ax.lines[1].get_label()
    fig2 = plotting.excursion_figure(T, {"passive": passive, "active": apart})
    assert [line.get_label() for line in fig2.axes[0].lines] == ["passive", "active"]
    plt.close("all")


def _band_limits(patch):
    """(low, high) in data units of a horizontal band (axhspan: Rectangle or Polygon, y in data units)."""
    path = patch.get_patch_transform().transform(patch.get_path().vertices)
    return float(path[:, 1].min()), float(path[:, 1].max())


def test_peak_range_band_and_its_bad_input():
    import matplotlib.pyplot as plt

    fig = plotting.excursion_figure(T, {"active": 80 * np.sin(2 * T)}, peak_range=(50.0, 144.0), peak_range_label="r")
    (band,) = fig.axes[0].patches
    assert band.get_label() == "r" and _band_limits(band) == (50.0, 144.0)
    plt.close(fig)
    with pytest.raises(ValueError, match=r"peak_range = \(2.0, 1.0\) must be finite \(low, high\) with low <= high"):
        plotting.excursion_figure(T, {"active": T}, peak_range=(2.0, 1.0))
