"""Plots and tables shared by the occupant and NBDL scenarios (docs/scoring.md "Plots").

- :func:`plot_excursions` / :func:`excursion_figure`: signals against time (e.g. passive
  and active head excursion) over an optional corridor band and reference curves.
  A published range of a peak value (e.g. the braking plausibility range the summary checks) is
  drawn as a horizontal band; curves that coincide say so in the legend (:func:`coinciding`).
- :func:`stick_figure_sequence` / :func:`stick_figure`: snapshots of a chain of points
  (pelvis, lumbar, T5, neck, head markers) in the x-z (side) plane, and in the y-z (front) plane
  when the chain moves sideways; labels placed so that they do not overlap.
- :func:`summary_table`: rows of numbers as a plain-text or Markdown table.

matplotlib with the Agg backend (files only, no display). The ``*_figure`` functions
return the :class:`matplotlib.figure.Figure` (the caller closes it); the ``plot_*``
functions write a file, close the figure and return the path.
"""

from __future__ import annotations

import math
import os
from typing import Mapping, Optional, Sequence

import numpy as np

from ..signals import as_corridor, as_signal

__all__ = [
    "COINCIDE_FRACTION",
    "LATERAL_FRACTION",
    "coinciding",
    "excursion_figure",
    "plot_excursions",
    "stick_figure",
    "stick_figure_sequence",
    "summary_table",
]

#: Two curves coincide (and the legend says so) when their largest difference is at most this fraction
#: of the range spanned by all the figure's curves: 1 %, about a line width on a 4-inch plot.
COINCIDE_FRACTION = 0.01

#: A stick figure gets its front view (y-z) only when the points' lateral range (y, over all snapshots)
#: exceeds this fraction of their range in x or z; below it the front view would be an empty line.
LATERAL_FRACTION = 0.02


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(time, signals: Mapping[str, object]):
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time must be 1-D with >= 2 samples, got shape {t.shape}")
    if not isinstance(signals, Mapping) or not signals:
        raise TypeError("signals must be a non-empty dict {label: values (n,)}")
    out = {}
    for label, values in signals.items():
        v = np.asarray(values, dtype=float)
        if v.shape != t.shape:
            raise ValueError(f"signals[{label!r}] must have the shape of time {t.shape}, got {v.shape}")
        out[str(label)] = v
    return t, out


def coinciding(signals: Mapping[str, np.ndarray], fraction: float = COINCIDE_FRACTION):
    """{label: (earlier label, largest difference / range)} for each signal that coincides with one
    before it: the largest absolute difference is at most ``fraction`` of the range (max - min) of all
    the signals together (for an all-constant set: any difference > 0 is too much).
    signals : {label: (n,) array}, all of one shape, in plotting order."""
    items = [(label, np.asarray(v, dtype=float)) for label, v in signals.items()]
    finite = [v[np.isfinite(v)] for _, v in items]
    finite = [v for v in finite if v.size]
    span = float(max(v.max() for v in finite) - min(v.min() for v in finite)) if finite else 0.0
    out = {}
    for i, (label, values) in enumerate(items):
        for other, earlier in items[:i]:
            difference = np.abs(values - earlier)
            if not np.all(np.isfinite(difference)):
                continue
            largest = float(difference.max())
            if largest <= fraction * span or largest == 0.0:
                out[label] = (other, largest / span if span > 0 else 0.0)
                break
    return out


def excursion_figure(
    time,
    signals: Mapping[str, object],
    corridor=None,
    references: Optional[Mapping] = None,
    title: str = "",
    xlabel: str = "time [s]",
    ylabel: str = "excursion [mm]",
    corridor_label: str = "corridor",
    styles: Optional[Mapping[str, dict]] = None,
    peak_range: Optional[Sequence[float]] = None,
    peak_range_label: str = "published range of the peak",
):
    """A figure of signals against time over an optional corridor band.

    time : (n,); signals : {label: (n,)} in plotting order (e.g. {"passive": ..., "active": ...});
    corridor : (m, 3) array / :class:`ephc.validation.signals.Corridor` / path (time, lower, upper), drawn as a
        grey band; references : {label: (k, 2) array (time, value), Signal or path} drawn dashed
        (e.g. volunteers); peak_range : (low, high), a range the peak of a signal should fall in, drawn as
        a green horizontal band (``ax.patches[0]``, labelled ``peak_range_label``); all in the units of
        the axes; styles : {label: matplotlib line keyword arguments}.
    One line per signal in the order given (``ax.lines[i]``), references after them. A signal that
    coincides with an earlier one (:func:`coinciding`) is drawn dashed and its legend entry says so.
    Returns the Figure.
    """
    t, series = _series(time, signals)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    if corridor is not None:
        band = as_corridor(corridor, "corridor")
        ax.fill_between(band.time, band.lower, band.upper, color="0.85", label=corridor_label, zorder=0)
    if peak_range is not None:
        low, high = (float(v) for v in peak_range)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"peak_range = {tuple(peak_range)!r} must be finite (low, high) with low <= high")
        ax.axhspan(low, high, color="tab:green", alpha=0.15, lw=0, label=peak_range_label, zorder=0)
    styles = styles or {}
    same = coinciding(series)
    for label, values in series.items():
        style = dict(styles.get(label, {}))
        shown = label
        if label in same:
            other, share = same[label]
            shown = f"{label} (coincides with {other}: largest difference {100 * share:.2g} % of the range)"
            style.setdefault("ls", "--")
        ax.plot(t, values, label=shown, **style)
    for label, data in (references or {}).items():
        ref = as_signal(data, f"references[{label!r}]")
        ax.plot(ref.time, ref.value, ls="--", lw=0.9, label=label, **styles.get(label, {}))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _save(fig, out_path, dpi):
    """Writes fig to out_path (its folder made if missing; format by suffix), closes it, returns the path."""
    folder = os.path.dirname(os.fspath(out_path))
    if folder:
        os.makedirs(folder, exist_ok=True)
    try:
        fig.savefig(out_path, dpi=dpi)
    finally:
        _pyplot().close(fig)
    return os.fspath(out_path)


def plot_excursions(
    out_path, time, signals: Mapping[str, object], corridor=None, references=None, dpi=120, **options
) -> str:
    """Writes :func:`excursion_figure` to ``out_path`` (PNG, PDF, SVG by suffix); returns the path.

    Arguments as :func:`excursion_figure` (``options``: title, xlabel, ylabel, corridor_label, styles).
    """
    fig = excursion_figure(time, signals, corridor=corridor, references=references, **options)
    return _save(fig, out_path, dpi)


def _points_by_time(times, points_by_time):
    t = np.asarray(times, dtype=float).ravel()
    if isinstance(points_by_time, Mapping):
        frames = [np.asarray(points_by_time[k], dtype=float) for k in points_by_time]
    else:
        frames = [np.asarray(p, dtype=float) for p in points_by_time]
    if len(frames) != t.size or t.size == 0:
        raise ValueError(f"points_by_time must hold one (k, 3) array per time: {t.size} times, {len(frames)} frames")
    for i, frame in enumerate(frames):
        if frame.ndim != 2 or frame.shape[1] != 3 or frame.shape[0] < 1:
            raise ValueError(f"points_by_time[{i}] must have shape (k, 3) [x, y, z], got {frame.shape}")
        if frame.shape != frames[0].shape:
            raise ValueError(f"points_by_time[{i}] has {frame.shape[0]} points, frame 0 has {frames[0].shape[0]}")
        if not np.all(np.isfinite(frame)):
            raise ValueError(f"points_by_time[{i}] holds NaN or inf")
    return t, np.stack(frames)


def _place_labels(fig, ax, points, texts, fontsize=7):
    """Writes texts beside the points (display positions fixed first), each moved up or down in steps of
    its height until its box overlaps no label placed before it; a moved label gets a thin leader line.
    points : (k, 2) in data coordinates. Returns the Annotation objects (texts only, in the given order)."""
    fig.canvas.draw()  # fixes the limits (equal aspect) so that data -> display is final
    renderer = fig.canvas.get_renderer()
    placed, out = [], [None] * len(texts)
    order = sorted(range(len(texts)), key=lambda n: -points[n][1])  # top to bottom
    for n in order:
        point = tuple(points[n])
        for step in range(41):
            shift = (step + 1) // 2 * (1 if step % 2 else -1) * (fontsize + 2)  # 0, +1, -1, +2, ... lines
            text = ax.annotate(texts[n], point, fontsize=fontsize, xytext=(4, 3 + shift), textcoords="offset points")
            box = text.get_window_extent(renderer).expanded(1.05, 1.1)
            if not any(box.overlaps(other) for other in placed) or step == 40:
                break
            text.remove()
        if shift:
            ax.annotate(
                "",
                point,
                xytext=(4, 3 + shift + fontsize / 2),
                textcoords="offset points",
                arrowprops=dict(arrowstyle="-", lw=0.4, color="0.5", shrinkA=0, shrinkB=0),
            )
        placed.append(box)
        out[n] = text
    return out


def stick_figure(
    times,
    points_by_time,
    labels: Optional[Sequence[str]] = None,
    scale: float = 1.0,
    unit: str = "mm",
    title: str = "",
    cmap: str = "viridis",
):
    """A figure of a chain of points at several times: side view (x-z), and front view (y-z) when the
    chain moves sideways (its lateral range exceeds :data:`LATERAL_FRACTION` of its x or z range; a
    planar motion gets the side view alone instead of an empty second view).

    times : (s,) [s]; points_by_time : (s, k, 3) array, a sequence of s (k, 3) arrays or a dict
        {time: (k, 3)} (in the order of ``times``), points in chain order (e.g. pelvis, lumbar, T5,
        neck, head) in the vehicle frame [m] (x forward, y left, z up); scale : factor to the plotted
        unit (1000 for m -> mm) and ``unit`` its name; labels : (k,) marker names, written at the
        first snapshot in each view without overlapping one another (``ax.texts``).
    Axes 0 (x-z) and, if drawn, 1 (y-z) hold one line per snapshot (``ax.lines[i]``, colour by time);
    the time legend is in the last view. Returns the Figure.
    """
    t, frames = _points_by_time(times, points_by_time)
    if labels is not None and len(labels) != frames.shape[1]:
        raise ValueError(f"labels must name the {frames.shape[1]} points, got {len(labels)}")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale = {scale!r} is out of range: must be finite and > 0")
    plt = _pyplot()
    extent = np.ptp(frames.reshape(-1, 3), axis=0)
    lateral = extent[1] > LATERAL_FRACTION * max(extent[0], extent[2])
    views = [(0, 2, "x (forward)", "z (up)", "side view (x-z)")]
    if lateral:
        views.append((1, 2, "y (left)", "z (up)", "front view (y-z)"))
    fig, axes = plt.subplots(1, len(views), figsize=(10, 4.5) if lateral else (7.5, 4.5), squeeze=False)
    axes = list(axes[0])
    colours = plt.get_cmap(cmap)(np.linspace(0.0, 1.0, t.size)) if t.size > 1 else [plt.get_cmap(cmap)(0.0)]
    for ax, (i, j, xl, yl, name) in zip(axes, views):
        for k in range(t.size):
            ax.plot(
                frames[k, :, i] * scale,
                frames[k, :, j] * scale,
                "o-",
                ms=3,
                lw=1.2,
                color=colours[k],
                label=f"{t[k]:.3g} s",
            )
        ax.set_xlabel(f"{xl} [{unit}]")
        ax.set_ylabel(f"{yl} [{unit}]")
        ax.set_title(name)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    axes[-1].legend(fontsize=7, title="time", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if labels is not None:
        for ax, (i, j, *_rest) in zip(axes, views):
            _place_labels(fig, ax, frames[0][:, [i, j]] * scale, list(labels))
    return fig


def stick_figure_sequence(out_path, times, points_by_time, labels=None, dpi=120, **options) -> str:
    """Writes :func:`stick_figure` to ``out_path``; returns the path (options: scale, unit, title, cmap)."""
    fig = stick_figure(times, points_by_time, labels=labels, **options)
    return _save(fig, out_path, dpi)


def _cell(value, digits):
    if isinstance(value, bool) or value is None:
        return "" if value is None else str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return "nan"
        return f"{value:.{digits}g}"
    return str(value)


def summary_table(rows, columns: Optional[Sequence[str]] = None, markdown: bool = False, digits: int = 4) -> str:
    """Formats rows as a table.

    rows : a sequence of dicts (keys are column names; missing cells empty) or of sequences
        (then ``columns`` names them). columns : column order (default: keys in first-seen order).
    markdown : a Markdown pipe table; else plain text with aligned columns.
    digits : significant digits of floats. Returns the table as one string (no trailing newline).
    """
    rows = list(rows)
    if columns is None:
        if rows and not isinstance(rows[0], Mapping):
            raise ValueError("summary_table: rows given as sequences need columns=[...]")
        columns = []
        for row in rows:
            for key in row:
                if key not in columns:
                    columns.append(key)
    columns = [str(c) for c in columns]
    cells = []
    for i, row in enumerate(rows):
        if isinstance(row, Mapping):
            cells.append([_cell(row.get(c), digits) for c in columns])
        else:
            row = list(row)
            if len(row) != len(columns):
                raise ValueError(f"summary_table: row {i} has {len(row)} cells, {len(columns)} columns")
            cells.append([_cell(v, digits) for v in row])
    if markdown:
        lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in cells]
        return "\n".join(lines)
    widths = [max([len(c)] + [len(r[j]) for r in cells]) for j, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)).rstrip(), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in cells]
    return "\n".join(lines)
