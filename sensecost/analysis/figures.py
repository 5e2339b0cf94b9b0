"""Plot functions over the published frames: each figure draws a CSV that sits beside it.

- ``curves_figure`` / ``plot_curves``: learning curves with CI bands from curves.csv,
  a column per env (at most ``MAX_COLUMNS`` per row), a row per metric.
- ``final_figure`` / ``plot_final``: final greedy metrics with CIs from summary.csv.
- ``sweep_figure`` / ``plot_sweep``: each metric against the swept value (summary.csv),
  on a numeric axis when the sweep is over one number (log where it spans decades).
- ``plot_trajectories``, ``plot_visits``, ``trajectories_figure``: the median seed's
  recorded greedy decisions and its state-visit heatmap on a grid map, from
  trajectories.csv and visits.csv (which carry the map's cells).
- ``plot_profiles``, ``plot_aggregate_intervals``, ``plot_improvement``: aggregates across
  many envs (beyond.py's tables).

One visual language for every figure of every spec:

- **Colour is the agent**, from one table (``KIND_COLORS``, then ``FALLBACK_COLORS``:
  ``series_colors``), the same in every panel and at every sweep point.
- **A sweep point is a line style** (and marker) in line plots, a labelled bar in bar
  plots, a position on the x axis in ``sweep_figure``; an env is a column of panels (or,
  in ``sweep_figure``, a line style and marker).
- **Runs a sweep does not touch are drawn once**: ``same`` (``figure_args``) names, per
  (env, agent), the sweep points whose runs are identical (equal cache keys, e.g. the q
  agent of a sweep over the skip agent's cost); they are drawn once, labelled "every
  point" (in ``sweep_figure``: a horizontal line with its band).
- **Sizes**: every text at least ``MIN_FONT`` pt at the published size (``DPI``), at most
  ``MAX_COLUMNS`` panels per row, bars outlined and a marker on bars of (nearly) zero
  height, which a plain bar would hide.
- **A caption** under every figure-level plot: seeds, interval, smoothing and which
  episodes (greedy evaluation or epsilon-greedy training) are drawn (``captions``).

Every plot function takes ``ax=None`` (``axes=None`` for several panels), draws into a new
``matplotlib.figure.Figure`` when none is given, and returns the figure; saving it is the
caller's job. No pyplot state is touched.
"""

from __future__ import annotations

import math
import textwrap
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, Normalize, to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle
from matplotlib.patheffects import withStroke
from matplotlib.transforms import ScaledTranslation

from sensecost.analysis.curves import WINDOW
from sensecost.envs.actions import ACTION_DELTAS
from sensecost.envs.gym import CELL_COLORS, cell_kind
from sensecost.experiment.matrix import RunTask

DPI = 100
#: The smallest text of any figure, in points at the published size.
MIN_FONT = 9.0
#: Font sizes (pt): tick labels, axis labels, panel titles, figure titles, legends, the
#: caption, and text drawn on maps (k on an arrow, S and G).
TICK_FONT = 9.5
LABEL_FONT = 10.0
TITLE_FONT = 10.5
SUPTITLE_FONT = 12.0
LEGEND_FONT = 9.5
CAPTION_FONT = 9.0
MAP_FONT = 9.0
#: Panels per row, at most (more envs wrap onto further rows).
MAX_COLUMNS = 4
#: Metric panels wider than this (inches: many bars or sweep points) are one a row.
WIDE_PANEL = 7.0

# Okabe & Ito (2008), "Color Universal Design": distinguishable with every common form of
# colour blindness. The thesis draws Q orange and its own agent green.
OKABE_ITO = {
    "orange": "#E69F00",
    "sky blue": "#56B4E9",
    "bluish green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
    "black": "#000000",
}
#: The colour table: the colour of each agent kind; agents of a kind already drawn take
#: the next unused entry of ``FALLBACK_COLORS``.
KIND_COLORS = {
    "q": OKABE_ITO["orange"],
    "skip": OKABE_ITO["bluish green"],
    "fixed": OKABE_ITO["blue"],
    "temporl": OKABE_ITO["vermillion"],
    "amrl": OKABE_ITO["reddish purple"],
    "atm": OKABE_ITO["sky blue"],
}
FALLBACK_COLORS = (
    OKABE_ITO["sky blue"],
    OKABE_ITO["black"],
    OKABE_ITO["blue"],
    OKABE_ITO["vermillion"],
    OKABE_ITO["reddish purple"],
    OKABE_ITO["orange"],
    OKABE_ITO["bluish green"],
    OKABE_ITO["yellow"],
)
#: Colormap of the state-visit heatmaps.
VISITS_CMAP = "magma_r"
#: Line style and marker of the i-th sweep point (of the i-th env in ``plot_sweep``);
#: the pairs repeat after ``len(LINESTYLES) * len(MARKERS)``.
LINESTYLES = ("-", (0, (4, 1.5)), (0, (1, 1.2)), (0, (5, 1.5, 1, 1.5)), (0, (2, 2.5)), (0, (8, 2)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
#: How far apart (inches) ``plot_sweep`` draws the envs' markers at one point.
DODGE_INCHES = 0.06
#: Sweep points named on the x axis of ``plot_sweep`` (more are numbered).
MAX_TICK_LABELS = 12
#: A numeric sweep is drawn on a log axis (symlog with a zero) when its largest value is
#: at least this many times its smallest positive one.
LOG_RATIO = 20.0
#: A bar lower than this fraction of its panel's largest |value| gets a marker at its
#: value, so that a bar of (nearly) zero height is seen.
ZERO_FRACTION = 0.01

#: Axis label of each metric.
METRIC_LABELS = {
    "ext_return": "return (extrinsic, undiscounted)",
    "total_return": "return (extrinsic + intrinsic)",
    "decisions": "decisions per episode",
    "observations": "observations per episode",
    "steps": "environment steps per episode",
    "success": "goal reached (fraction)",
    "episodes_to_50": "episodes to 50% of the undiscounted DP return",
    "episodes_to_90": "episodes to 90% of the undiscounted DP return",
}
TRAJECTORY_COLOR = OKABE_ITO["vermillion"]  # high contrast on white, blue, grey and black
#: The opacity key of the trajectory arrows (``plot_trajectories``: 0.2 .. 1).
OPACITY_RAMP = [(0.15, 0.15, 0.15, a) for a in np.linspace(0.2, 1.0, 64)]

#: The interval every table and figure draws (``summary.mean_ci``, ``stats.curve_band``).
INTERVAL = "95% bootstrap CI of the mean over seeds"
#: What "every point" of a sweep is called where one series stands for all of them.
EVERY_POINT = "every point"


# ----------------------------------------------------------------------------- helpers


def series_colors(labels: Sequence[str], kinds: Sequence[str | None] | None = None) -> dict:
    """A distinct colour for each label, in order: its kind's ``KIND_COLORS`` entry when no
    earlier label took it, else the next unused ``FALLBACK_COLORS``."""
    kinds = list(kinds) if kinds is not None else [None] * len(labels)
    colors: dict[str, str] = {}
    for label, kind in zip(labels, kinds, strict=True):
        if label in colors:
            continue
        used = set(colors.values())
        by_kind = KIND_COLORS.get(kind) if kind is not None else None
        if by_kind is not None and by_kind not in used:
            colors[label] = by_kind
            continue
        free = [c for c in FALLBACK_COLORS if c not in used]
        colors[label] = free[0] if free else FALLBACK_COLORS[len(colors) % len(FALLBACK_COLORS)]
    return colors


def agent_colors(frame: pd.DataFrame) -> dict[str, str]:
    """agent -> colour (``series_colors`` over the frame's agents in order of appearance,
    by their ``kind`` where the frame has one): the colour table of every figure."""
    agents = list(dict.fromkeys(frame["agent"].tolist()))
    kinds = _kinds(frame)
    return series_colors(agents, [kinds.get(a) for a in agents])


def _kinds(frame: pd.DataFrame) -> dict[str, str | None]:
    """agent -> kind from a frame's ``agent`` and ``kind`` columns."""
    if "kind" not in frame.columns:
        return {}
    return dict(zip(frame["agent"].tolist(), frame["kind"].tolist(), strict=True))


def point_style(i: int) -> tuple[object, str]:
    """(line style, marker) of the i-th sweep point."""
    return LINESTYLES[i % len(LINESTYLES)], MARKERS[(i // len(LINESTYLES) + i) % len(MARKERS)]


def _darker(color, factor: float = 0.62) -> tuple[float, float, float]:
    return tuple(factor * c for c in to_rgb(color))


def _new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.get_figure(root=True), ax
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    return fig, fig.add_subplot()


def _panel_grid(
    fig: Figure | None, axes, shape: tuple[int, int], size
) -> tuple[Figure, np.ndarray]:
    if axes is None:
        fig = Figure(figsize=size, dpi=DPI, layout="constrained")
        return fig, fig.subplots(*shape, squeeze=False)
    axes = np.asarray(axes, dtype=object)
    if axes.size != shape[0] * shape[1]:
        raise ValueError(f"axes must hold {shape[0]} x {shape[1]} Axes, got {axes.size}")
    axes = axes.reshape(shape)
    return axes.flat[0].get_figure(root=True), axes


def _style_axes(ax: Axes) -> None:
    ax.tick_params(labelsize=TICK_FONT)
    ax.xaxis.label.set_fontsize(LABEL_FONT)
    ax.yaxis.label.set_fontsize(LABEL_FONT)
    ax.title.set_fontsize(TITLE_FONT)


def series_gid(kind: str, *labels: str) -> str:
    """The gid of a drawn series: ``kind`` and its labels, joined by "|" (tests and
    readers find a figure's data by it)."""
    return "|".join((kind, *labels))


def _header() -> Line2D:
    """The invisible handle of a legend section's heading."""
    return Line2D([], [], linestyle="none", marker=None, label="")


def section_legend(fig: Figure, sections: Sequence[tuple[str | None, list[tuple[str, object]]]]):
    """One legend right of the panels, in sections: (heading or None, [(label, handle)]);
    headings in bold. Returns the legend (None when there is nothing to show)."""
    handles, labels, headings = [], [], []
    for heading, entries in sections:
        if not entries:
            continue
        if heading is not None:
            handles.append(_header())
            labels.append(heading)
            headings.append(len(labels) - 1)
        for label, handle in entries:
            handles.append(handle)
            labels.append(label)
    if not handles:
        return None
    legend = fig.legend(
        handles, labels, loc="outside right upper", frameon=False, fontsize=LEGEND_FONT,
        handlelength=3.6, borderaxespad=0.2,
    )  # fmt: skip
    for i, text in enumerate(legend.get_texts()):
        if i in headings:
            text.set_fontweight("bold")
    return legend


def _agent_entries(agents: Sequence[str], colors: dict, notes: dict | None = None) -> list:
    notes = notes or {}
    return [
        (f"{a}: {notes[a]}" if a in notes else a, Patch(facecolor=colors[a], edgecolor="none"))
        for a in agents
    ]


def _count(values) -> str | None:
    """Counts (seeds, episodes; a number or several) as text, "3", or "2-3" where they
    differ; None for none."""
    if values is None:
        return None
    vals = sorted({int(v) for v in np.atleast_1d(values) if v is not None and not pd.isna(v)})
    if not vals:
        return None
    return str(vals[0]) if len(vals) == 1 else f"{vals[0]}\N{EN DASH}{vals[-1]}"


def add_caption(fig: Figure, text: str) -> None:
    """``text`` as the figure's caption line(s), under everything (wrapped to its width);
    its gid is "caption"."""
    width = fig.get_size_inches()[0]
    wrapped = textwrap.fill(text, max(40, int(width * 72 / (CAPTION_FONT * 0.56))))
    label = fig.supxlabel(wrapped, fontsize=CAPTION_FONT, color="0.2")
    label.set_gid("caption")


def caption_of(fig: Figure) -> str | None:
    """The caption ``add_caption`` gave ``fig`` (None without one)."""
    label = getattr(fig, "_supxlabel", None)
    return label.get_text() if label is not None and label.get_gid() == "caption" else None


def points_note(frame: pd.DataFrame, sweep_points) -> str:
    """The title's note " (4 of 5 sweep points)" when ``frame`` holds fewer sweep points than the
    ``sweep_points`` of its spec (partial data, or a figure restricted to some), else ""."""
    shown = (
        [p for p in dict.fromkeys(frame["point"].tolist()) if p != ""] if "point" in frame else []
    )
    if sweep_points and len(shown) < int(sweep_points):
        return f" ({len(shown)} of {int(sweep_points)} sweep points)"
    return ""


def _seeds_of(frame: pd.DataFrame, seeds):
    """The seeds given, else the frame's ``n_seeds`` (None without either)."""
    if seeds is not None:
        return seeds
    return frame["n_seeds"].to_numpy() if "n_seeds" in frame.columns else None


def captions(kind: str, **facts) -> str:
    """The caption of a figure ``kind`` ("final", "sweep", "curves", "eval", "trajectories",
    "aggregates") from its facts (a count, or several; a fact not given is left out):
    ``seeds``; ``episodes``, the final greedy episodes per seed; ``window``, the
    smoothing of training curves (episodes); ``recorded``, the greedy episodes recorded
    for trajectories; ``train_episodes``; ``envs``, the envs the aggregates score."""
    n = {k: _count(v) for k, v in facts.items()}

    def some(key: str, text: str, default: str = "") -> str:
        return text.format(n[key]) if n.get(key) else default

    over_seeds = some("seeds", "mean over {} seeds", "mean over seeds")
    if kind in ("final", "sweep"):
        return (
            "Greedy evaluation of the final policy: each seed's mean over its "
            f"{some('episodes', '{} ')}final greedy episodes (no smoothing); {over_seeds}, "
            f"error bars: {INTERVAL} (BCa)."
        )
    if kind == "curves":
        window = some("window", "{} episodes", f"min({WINDOW}, episodes) episodes")
        return (
            "Epsilon-greedy training episodes, each seed smoothed by a trailing mean over "
            f"{window}; line: {over_seeds}, band: {INTERVAL} (percentile, resampling seeds)."
        )
    if kind == "eval":
        return (
            "Greedy evaluation during training (each point the mean over its greedy "
            f"episodes, no smoothing); line: {over_seeds}, band: {INTERVAL} "
            "(percentile, resampling seeds)."
        )
    if kind == "trajectories":
        return (
            f"One seed per agent, the median {some('seeds', 'of {} ', 'seed ')}(median final "
            "greedy return; no interval, no smoothing): its decisions and visits in "
            f"{some('recorded', '{} ', 'the ')}recorded final greedy episodes, and its "
            f"visits in all {some('train_episodes', '{} ')}epsilon-greedy training episodes."
        )
    if kind == "aggregates":
        return (
            "Scores: each run's final greedy return (undiscounted) over its env's DP "
            f"optimum; {some('envs', '{} envs', 'the envs')} x "
            f"{some('seeds', '{} seeds', 'the seeds')} per agent; 95% stratified bootstrap "
            "CI over seeds within envs (no smoothing)."
        )
    raise ValueError(f"no caption for figure kind {kind!r}")


def aggregate_caption(seeds=None, envs=None) -> str:
    """The caption of the aggregate figures from ``figure_args``' "aggregates" facts."""
    return captions("aggregates", seeds=seeds, envs=envs)


# ------------------------------------------------------------------ sweeps, shared runs


def _fmt_value(v) -> str:
    if isinstance(v, bool | np.bool_):
        return str(bool(v)).lower()
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return f"{float(v):g}"
    return str(v)


def _missing_value(v) -> bool:
    return v is None or v is pd.NA or (isinstance(v, float | np.floating) and math.isnan(v))


def _number(v) -> float | None:
    if isinstance(v, bool | np.bool_) or v is None or v is pd.NA:
        return None
    if isinstance(v, int | float | np.integer | np.floating) and math.isfinite(float(v)):
        return float(v)
    return None


@dataclass(frozen=True)
class SweepAxis:
    """How a frame's sweep points are placed and named.

    Attributes:
        points: the points, in the frame's order.
        column: the swept column that tells the points apart (None: the point labels do).
        labels: point -> its short name (the column's value, else the point label).
        positions: point -> x position (the value on a numeric axis, else its index).
        scale: "linear", "log" or "symlog" (numeric axis), or "category".
        linthresh: the linear range of a "symlog" axis (the smallest positive value).
    """

    points: tuple[str, ...]
    column: str | None
    labels: dict
    positions: dict
    scale: str
    linthresh: float | None = None

    @property
    def numeric(self) -> bool:
        return self.scale != "category"

    @property
    def title(self) -> str:
        return self.column if self.column is not None else "sweep point"

    def index(self, point: str) -> int:
        return self.points.index(point)

    def name(self, points: Sequence[str]) -> str:
        """The name of a series that stands for ``points``: ``EVERY_POINT`` for all of
        them (of several), else their short names."""
        if len(self.points) > 1 and set(points) == set(self.points):
            return EVERY_POINT
        return ", ".join(self.labels[p] for p in points)

    def axis_label(self) -> str:
        if self.scale == "log":
            return f"{self.title} (log scale)"
        if self.scale == "symlog":
            return f"{self.title} (log scale; linear from 0 to {self.linthresh:g})"
        return self.title


def _swept_columns(frame: pd.DataFrame) -> list[str]:
    cols = list(frame.columns)
    if "point" not in cols or "env" not in cols:
        return []
    return cols[cols.index("point") + 1 : cols.index("env")]


def sweep_axis(frame: pd.DataFrame) -> SweepAxis | None:
    """The ``SweepAxis`` of a frame with sweep points (None without: one point, "").

    The swept-value columns sit between ``point`` and ``env`` (``frame.label_columns``).
    When exactly one of them tells the points apart, the points are named by its values
    (by their labels where a point leaves it unset, as variants do); when those are
    distinct numbers, the axis is numeric: linear, or log (symlog with a zero) when the largest
    is at least ``LOG_RATIO`` times the smallest positive value; otherwise categorical.
    """
    points = tuple(dict.fromkeys(frame["point"].tolist()))
    if not points or points == ("",):
        return None
    firsts = frame.drop_duplicates("point")
    swept = [c for c in _swept_columns(frame) if c in firsts.columns]
    values = {c: dict(zip(firsts["point"], firsts[c], strict=True)) for c in swept}
    varying = [c for c in swept if len({_fmt_value(v) for v in values[c].values()}) > 1]
    if len(points) == 1 and len(swept) == 1:
        varying = swept
    if len(varying) != 1:
        labels = {p: p for p in points}
        return SweepAxis(
            points, None, labels, {p: float(i) for i, p in enumerate(points)}, "category"
        )
    column = varying[0]
    if any(_missing_value(values[column][p]) for p in points):  # variants that leave it
        labels = {p: p for p in points}
        return SweepAxis(
            points, None, labels, {p: float(i) for i, p in enumerate(points)}, "category"
        )
    labels = {p: _fmt_value(values[column][p]) for p in points}
    numbers = {p: _number(values[column][p]) for p in points}
    distinct = len(set(numbers.values())) == len(points)
    if len(points) < 2 or not distinct or any(v is None for v in numbers.values()):
        return SweepAxis(
            points, column, labels, {p: float(i) for i, p in enumerate(points)}, "category"
        )
    xs = np.array(list(numbers.values()))
    positive = xs[xs > 0]
    scale, linthresh = "linear", None
    if len(positive) and (xs >= 0).all() and positive.max() / positive.min() >= LOG_RATIO:
        if (xs == 0).any():
            scale, linthresh = "symlog", float(positive.min())
        else:
            scale = "log"
    return SweepAxis(points, column, labels, numbers, scale, linthresh)


def _set_sweep_xaxis(ax: Axes, axis: SweepAxis) -> None:
    """Ticks at the points (labelled by their values) on the axis' scale, slanted when
    two would touch."""
    if axis.scale == "log":
        ax.set_xscale("log")
    elif axis.scale == "symlog":
        ax.set_xscale("symlog", linthresh=axis.linthresh, linscale=0.6)
    ticks = [axis.positions[p] for p in axis.points]
    if axis.numeric or len(axis.points) <= MAX_TICK_LABELS:
        names = [axis.labels[p] for p in axis.points]
        at = np.sort(ax.xaxis.get_transform().transform(np.asarray(ticks, dtype=float)))
        span = float(at[-1] - at[0]) if len(at) > 1 else 1.0
        crowded = len(at) > 1 and float(np.diff(at).min()) < 0.12 * span * max(
            1.0, max(len(n) for n in names) / 4
        )
        long = crowded or sum(len(n) for n in names) > 40
        ax.set_xticks(ticks, names, rotation=35 if long else 0, ha="right" if long else "center")
        ax.minorticks_off()
        ax.set_xlabel(axis.axis_label())
    else:  # too many to name: their positions (every step-th), in the order of summary.csv
        step = -(-len(ticks) // (2 * MAX_TICK_LABELS))
        shown = list(range(0, len(ticks), step))
        ax.set_xticks([ticks[i] for i in shown], [str(i + 1) for i in shown], rotation=90)
        ax.set_xlabel(f"sweep point (1 .. {len(ticks)}, in the order of summary.csv)")


def same_points(frame: pd.DataFrame, same=None) -> dict[tuple[str, str, str], tuple[str, ...]]:
    """(point, env, agent) of every series to draw -> the sweep points it stands for.

    ``same``: [env, agent, [points...]] groups whose runs are identical (``figure_args``);
    of a group, only its first point present in ``frame`` is drawn, standing for every
    point of the group present. Every other series stands for its own point."""
    cols = (frame["point"].tolist(), frame["env"].tolist(), frame["agent"].tolist())
    keys = list(dict.fromkeys(zip(*cols, strict=True)))
    present = set(keys)
    out = {k: (k[0],) for k in keys}
    for env, agent, points in same or ():
        here = [p for p in points if (p, env, agent) in present]
        if len(here) < 2:
            continue
        for p in here[1:]:
            out.pop((p, env, agent), None)
        out[(here[0], env, agent)] = tuple(here)
    return {k: out[k] for k in keys if k in out}


def shared_notes(frame: pd.DataFrame, axis: SweepAxis | None, stands: dict) -> dict[str, str]:
    """agent -> legend note for agents whose every env stands for every point (their
    runs are the same at every point of the sweep)."""
    if axis is None or len(axis.points) < 2:
        return {}
    notes = {}
    for agent in dict.fromkeys(frame["agent"].tolist()):
        mine = [v for (p, e, a), v in stands.items() if a == agent]
        if mine and all(axis.name(v) == EVERY_POINT for v in mine):
            notes[agent] = f"same runs\nat {EVERY_POINT}"
    return notes


def series_styles(
    frame: pd.DataFrame, same=None
) -> dict[tuple[str, str], tuple[str, object, object]]:
    """(legend label, colour, line style) of each (point, agent) series of a frame that is
    drawn (``same_points``): the colour is the agent's (``agent_colors``), the line style
    the sweep point's (``point_style``; solid without a sweep and for a series that
    stands for every point), the label the agent's, with the point's name in a sweep."""
    colors = agent_colors(frame)
    axis = sweep_axis(frame)
    stands = same_points(frame, same)
    out = {}
    for (point, _, agent), points in stands.items():
        if (point, agent) in out:
            continue
        if axis is None:
            out[(point, agent)] = (agent, colors[agent], "-")
            continue
        name = axis.name(points)
        style = "-" if name == EVERY_POINT else point_style(axis.index(point))[0]
        out[(point, agent)] = (f"{agent}, {name}", colors[agent], style)
    return out


def figure_args(tasks: Sequence[RunTask], summary: pd.DataFrame | None = None) -> dict:
    """What each figure kind needs beyond its CSVs, as JSON-ready args (``DRAW``):
    {"final": ..., "sweep": ..., "curves": ..., "trajectories": ..., "aggregates": ...}.

    - ``same``: [env, agent, [points]] for the sweep points whose runs of (env, agent) are
      identical, seed by seed (equal cache keys): drawn once;
    - ``seeds``: the seeds stored per group (summary's ``n_seeds``: [n], or [min, max]
      where they differ);
    - ``episodes``: final greedy episodes per seed; ``window``: the smoothing window of
      the training curves; ``recorded``: greedy episodes recorded for the trajectories;
      ``train_episodes``: training episodes per run ([min, max] where they differ);
      ``envs``: the envs with a positive DP optimum the aggregates score;
      ``sweep_points``: how many sweep points the spec has (a figure of fewer says so).
    """
    keys: dict[tuple[str, str], dict[str, list]] = {}
    for t in sorted(tasks, key=lambda t: t.seed_index):
        keys.setdefault((t.env, t.agent), {}).setdefault(t.point, []).append(t.key)
    points = list(dict.fromkeys(t.point for t in tasks))
    same = []
    for (env, agent), by_point in keys.items():
        groups: dict[tuple, list[str]] = {}
        for point in points:
            if point in by_point:
                groups.setdefault(tuple(by_point[point]), []).append(point)
        same += [[env, agent, group] for group in groups.values() if len(group) > 1]

    def span(values) -> list[int]:
        vals = sorted({int(v) for v in values})
        return [] if not vals else [vals[0]] if len(vals) == 1 else [vals[0], vals[-1]]

    seeds = (
        span(summary["n_seeds"]) if summary is not None and "n_seeds" in summary else []
    ) or span([len({t.seed_index for t in tasks})] if tasks else [])
    episodes = span(t.config.episodes for t in tasks)
    positive: dict[str, int] = {}  # point -> envs with a positive DP optimum (aggregates)
    if summary is not None and "limit_return" in summary:
        rows = summary[pd.to_numeric(summary["limit_return"], errors="coerce") > 0]
        positive = {p: g["env"].nunique() for p, g in rows.groupby("point", sort=False)}
    swept = {"sweep_points": len(points)} if len(points) > 1 else {}
    final = {
        "same": same,
        "seeds": seeds,
        "episodes": span(t.config.eval.final_episodes for t in tasks),
        **swept,
    }
    return {
        "final": final,
        "sweep": dict(final),
        "curves": {
            "same": same,
            "seeds": seeds,
            "window": span(min(WINDOW, t.config.episodes) for t in tasks),
            **swept,
        },
        "trajectories": {
            "same": same,
            "seeds": seeds,
            "recorded": span(t.config.eval.trajectory_episodes for t in tasks),
            "train_episodes": episodes,
            **swept,
        },
        "aggregates": {"seeds": seeds, "envs": span(positive.values()) if positive else []},
    }


# ----------------------------------------------------------------------- learning curves


def plot_curves(
    curves: pd.DataFrame,
    env: str,
    metric: str = "ext_return",
    source: str = "train",
    ax: Axes | None = None,
    title: str | None = None,
    legend: bool = True,
    same=None,
) -> Figure:
    """One env's learning curves of ``metric``: a line per drawn (point, agent) series of
    the curves frame (``mean`` against ``episode``) and its band (``ci_low`` ..
    ``ci_high``); colour the agent, line style and marker the sweep point
    (``series_styles``; ``same``: see ``same_points``).

    Raises:
        ValueError: no rows for (env, source, metric).
    """
    rows = curves[(curves.env == env) & (curves.source == source) & (curves.metric == metric)]
    if rows.empty:
        raise ValueError(f"curves have no rows for env {env!r}, {source} {metric}")
    colors = agent_colors(curves)
    axis = sweep_axis(curves)
    stands = same_points(curves[curves.env == env], same)
    per_agent = Counter(a for _, _, a in stands)
    fig, ax = _new_axes(ax, (6.4, 4.0))
    for (point, agent), part in rows.groupby(["point", "agent"], sort=False):
        if (point, env, agent) not in stands:
            continue  # the same runs as a series drawn already
        color = colors[agent]
        x = part["episode"].to_numpy(dtype=float)
        name = axis.name(stands[(point, env, agent)]) if axis is not None else ""
        if axis is None or name == EVERY_POINT:
            style, marker, label = "-", None, agent if axis is None else f"{agent}, {name}"
        else:
            style, marker = point_style(axis.index(point))
            label = f"{agent}, {name}"
        ax.fill_between(
            x, part["ci_low"].to_numpy(dtype=float), part["ci_high"].to_numpy(dtype=float),
            color=color, alpha=0.2 if per_agent[agent] <= 2 else 0.1, linewidth=0,
        )  # fmt: skip
        every = max(1, len(x) // 6)
        ax.plot(
            x, part["mean"].to_numpy(dtype=float), color=color, linestyle=style,
            linewidth=1.6, label=label, gid=series_gid("curve", point, agent), marker=marker,
            markevery=(axis.index(point) % every if axis is not None else 0, every),
            markersize=4.5, markerfacecolor="white", markeredgecolor=color,
        )  # fmt: skip
    ax.set_xlabel("training episode" if source == "train" else "training episodes (greedy eval)")
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.set_title(env if title is None else title)
    ax.grid(True, alpha=0.3, linewidth=0.6)
    ax.margins(x=0.01)
    _style_axes(ax)
    if legend:
        ax.legend(loc="best", fontsize=LEGEND_FONT, framealpha=0.85)
    return fig


def _wrapped(n: int, per_row: int = MAX_COLUMNS) -> tuple[int, int]:
    """(rows, columns) of ``n`` panels, at most ``per_row`` a row."""
    cols = min(max(n, 1), per_row)
    return -(-max(n, 1) // cols), cols


def curves_figure(
    curves: pd.DataFrame,
    envs: Sequence[str] | None = None,
    metrics: Sequence[str] = ("ext_return", "decisions", "steps"),
    source: str = "train",
    axes=None,
    *,
    same=None,
    seeds=None,
    window=None,
    sweep_points=None,
) -> Figure:
    """Learning curves: a column per env (at most ``MAX_COLUMNS`` a row; more envs wrap
    onto further blocks of rows), a row per metric, one legend right of the panels
    (agents by colour; sweep points by line style), a caption below (``captions``)."""
    envs = list(dict.fromkeys(curves.env.tolist())) if envs is None else list(envs)
    metrics = list(metrics)
    blocks, cols = _wrapped(len(envs))
    shape = (blocks * len(metrics), cols)
    axis = sweep_axis(curves)
    legend_w = 2.2 if axis is not None else 1.4
    size = (0.7 + 3.3 * cols + legend_w, 1.5 + 2.45 * shape[0])
    fig, grid = _panel_grid(None, axes, shape, size)
    for i, env in enumerate(envs):
        block, col = divmod(i, cols)
        for m, metric in enumerate(metrics):
            ax = grid[block * len(metrics) + m, col]
            plot_curves(
                curves, env, metric, source, ax=ax, title=env if m == 0 else "", legend=False,
                same=same,
            )  # fmt: skip
            if m < len(metrics) - 1:
                ax.set_xlabel("")
            if col > 0:
                ax.set_ylabel("")
    for i in range(len(envs), blocks * cols):  # the empty panels of the last block
        block, col = divmod(i, cols)
        for m in range(len(metrics)):
            grid[block * len(metrics) + m, col].set_visible(False)
    colors = agent_colors(curves)
    agents = list(colors)
    stands = same_points(curves, same)
    sections = [("agent", _agent_entries(agents, colors, shared_notes(curves, axis, stands)))]
    if axis is not None:
        drawn = {p for (p, _, _), v in stands.items() if axis.name(v) != EVERY_POINT}
        entries = []
        for p in axis.points:
            if p in drawn:
                style, marker = point_style(axis.index(p))
                handle = Line2D(
                    [], [], color="0.3", linestyle=style, marker=marker, linewidth=1.6,
                    markersize=4.5, markerfacecolor="white",
                )  # fmt: skip
                entries.append((axis.labels[p], handle))
        sections.append((axis.title, entries))
    section_legend(fig, sections)
    what = "Learning curves" if source == "train" else "Greedy evaluation during training"
    fig.suptitle(what + points_note(curves, sweep_points), fontsize=SUPTITLE_FONT)
    if axes is None:
        facts = {"seeds": _seeds_of(curves, seeds), "window": window}
        add_caption(fig, captions("curves" if source == "train" else "eval", **facts))
    return fig


# ---------------------------------------------------------------------- final metrics


def _bar_layout(summary: pd.DataFrame, same=None):
    """Bars of a summary, env by env: [(env, [(point, agent, points stood for), ...])]
    (agents in order, each agent's points in sweep order)."""
    stands = same_points(summary, same)
    agents = list(dict.fromkeys(summary.agent.tolist()))
    out = []
    for env in dict.fromkeys(summary.env.tolist()):
        bars = [
            (p, a, v) for agent in agents for (p, e, a), v in stands.items()
            if e == env and a == agent
        ]  # fmt: skip
        out.append((env, bars))
    return out


def _bar_positions(layout) -> tuple[list[float], list[float]]:
    """(x of every bar in layout order, x of each env's centre): one unit per bar, a gap
    of one between envs."""
    xs, centres, x = [], [], 0.0
    for _, bars in layout:
        xs += [x + j for j in range(len(bars))]
        centres.append(x + (len(bars) - 1) / 2)
        x += len(bars) + 1
    return xs, centres


def plot_final(
    summary: pd.DataFrame, metric: str = "ext_return", ax: Axes | None = None, same=None
) -> Figure:
    """Bars of a summary metric, a group per env, a bar per drawn (point, agent) series
    (``same_points``) in the agent's colour, outlined, with its 95% CI
    (``metric_ci_low`` .. ``metric_ci_high``) as an error bar and a marker where the bar
    is (nearly) zero high. With sweep points, each bar is labelled by its point's value
    below and the envs are named above."""
    layout = _bar_layout(summary, same)
    xs, centres = _bar_positions(layout)
    axis = sweep_axis(summary)
    colors = agent_colors(summary)
    n_bars = len(xs)
    fig, ax = _new_axes(ax, (max(4.5, 1.4 + 0.3 * n_bars), 3.8))
    low_col, high_col = f"{metric}_ci_low", f"{metric}_ci_high"
    index = {
        k: i for i, k in enumerate(zip(summary.point, summary.env, summary.agent, strict=True))
    }
    top = max((abs(float(v)) for v in summary[metric] if not pd.isna(v)), default=1.0) or 1.0
    i = 0
    tick_names = []
    for env, bars in layout:
        for point, agent, points in bars:
            row = summary.iloc[index[(point, env, agent)]]
            mean = float(row[metric])
            low = float(row[low_col]) if low_col in row.index else mean
            high = float(row[high_col]) if high_col in row.index else mean
            color = colors[agent]
            x = xs[i]
            i += 1
            (bar,) = ax.bar(
                [x], [mean], 0.8, color=color, edgecolor=_darker(color), linewidth=0.9,
                label=agent, zorder=2,
            )  # fmt: skip
            bar.set_gid(series_gid("bar", point, env, agent))
            bar.sticky_edges.y.clear()  # a margin below 0: a zero bar is not on the spine
            if not math.isnan(mean) and abs(mean) <= ZERO_FRACTION * top:
                ax.plot(
                    [x], [mean], marker="o", markersize=5, color=color,
                    markeredgecolor=_darker(color, 0.4), zorder=4, linestyle="none",
                    gid=series_gid("zero", point, env, agent),
                )  # fmt: skip
            if not (math.isnan(low) or math.isnan(high)):
                yerr = [[max(mean - low, 0.0)], [max(high - mean, 0.0)]]
                ax.errorbar(
                    [x], [mean], yerr=yerr, fmt="none", ecolor="0.15", capsize=2.5, lw=1.0,
                    zorder=3,
                )  # fmt: skip
            tick_names.append(axis.name(points) if axis is not None else env)
    ax.axhline(0.0, color="0.35", linewidth=0.8, zorder=1)
    ax.margins(x=0.02, y=0.06)
    env_names = [e.replace("-", "\n", 1) for e, _ in layout]
    if axis is None:
        ax.set_xticks(centres, env_names)
    else:
        ax.set_xticks(xs, tick_names, rotation=90)
        ax.set_xlabel(axis.title)
        top_axis = ax.secondary_xaxis("top")
        top_axis.set_xticks(centres, [e for e, _ in layout])
        top_axis.tick_params(length=0, labelsize=TICK_FONT)
        edges = np.cumsum([len(b) + 1 for _, b in layout])[:-1] - 1
        for edge in edges:
            ax.axvline(edge, color="0.8", linewidth=0.8, zorder=0)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, axis="y", alpha=0.3, linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    _style_axes(ax)
    return fig


def _metric_panels(summary, metrics, plot, axes, width, title, legend_sections, caption):
    """``plot(summary, metric, ax=...)`` for each metric, in a grid of two columns (one
    for a single metric, or for panels wider than ``WIDE_PANEL``) of panels ``width``
    inches wide (at most ``2 * WIDE_PANEL``), a sectioned legend right of them, ``title``
    above and ``caption`` below."""
    width = min(width, 2 * WIDE_PANEL)
    ncols = 2 if len(metrics) > 1 and width <= WIDE_PANEL else 1
    nrows = -(-len(metrics) // ncols)
    legend_w = 1.9
    fig, grid = _panel_grid(
        None, axes, (nrows, ncols), (ncols * width + legend_w, 1.3 + 3.2 * nrows)
    )
    for ax, metric in zip(grid.flat, metrics, strict=False):
        plot(summary, metric, ax=ax)
    for ax in list(grid.flat)[len(metrics) :]:
        ax.set_visible(False)
    section_legend(fig, legend_sections)
    fig.suptitle(title, fontsize=SUPTITLE_FONT)
    if axes is None and caption:
        add_caption(fig, caption)
    return fig


def final_figure(
    summary: pd.DataFrame,
    metrics: Sequence[str] = ("ext_return", "success", "decisions", "steps"),
    axes=None,
    *,
    same=None,
    seeds=None,
    episodes=None,
    sweep_points=None,
) -> Figure:
    """``plot_final`` of each metric, one panel per metric (a 2 x 2 grid for four): the
    final greedy policies' mean over seeds and 95% CI, bars coloured by agent, sweep
    points named under their bars; legend and caption (``captions``)."""
    layout = _bar_layout(summary, same)
    n_bars = sum(len(b) for _, b in layout)
    width = max(4.6, 1.4 + 0.3 * n_bars)
    axis = sweep_axis(summary)
    colors = agent_colors(summary)
    notes = shared_notes(summary, axis, same_points(summary, same))
    sections = [("agent", _agent_entries(list(colors), colors, notes))]
    title = "Final greedy policy"
    if axis is not None:
        title += f" at each {axis.title}" if axis.column else " at each sweep point"
    title += points_note(summary, sweep_points)
    caption = captions("final", seeds=_seeds_of(summary, seeds), episodes=episodes)
    plot = _with(plot_final, same=same)
    return _metric_panels(summary, list(metrics), plot, axes, width, title, sections, caption)


def _with(plot, **kwargs):
    def draw(summary, metric, ax):
        return plot(summary, metric, ax=ax, **kwargs)

    return draw


# ----------------------------------------------------------------------------- sweeps


def plot_sweep(
    summary: pd.DataFrame, metric: str = "ext_return", ax: Axes | None = None, same=None
) -> Figure:
    """A summary metric against the sweep point, with 95% CI error bars, a line per (env,
    agent) in the agent's colour (an env a line style and marker). The x axis is the
    swept value when it is one number (``sweep_axis``: linear or log), else the points
    in order. A series whose runs are the same at every point (``same``) is one
    horizontal line with its band across the panel."""
    axis = sweep_axis(summary)
    if axis is None:
        raise ValueError("plot_sweep needs a summary with sweep points")
    keys = list(dict.fromkeys(zip(summary.env, summary.agent, strict=True)))
    envs = list(dict.fromkeys(e for e, _ in keys))
    colors = agent_colors(summary)
    stands = same_points(summary, same)
    fig, ax = _new_axes(ax, (max(4.6, 1.5 + 0.8 * len(axis.points)), 3.8))
    low_col, high_col = f"{metric}_ci_low", f"{metric}_ci_high"
    for env, agent in keys:
        part = summary[(summary.env == env) & (summary.agent == agent)]
        mean = part[metric].to_numpy(dtype=float)
        low = part[low_col].to_numpy(dtype=float) if low_col in part else mean
        high = part[high_col].to_numpy(dtype=float) if high_col in part else mean
        style, marker = point_style(envs.index(env))
        color = colors[agent]
        drawn = [v for (p, e, a), v in stands.items() if e == env and a == agent]
        if len(drawn) == 1 and axis.name(drawn[0]) == EVERY_POINT:
            line = ax.axhline(
                mean[0], color=color, linestyle=style, linewidth=1.5,
                gid=series_gid("sweep", env, agent),
            )  # fmt: skip
            if not (np.isnan(low[0]) or np.isnan(high[0])):
                ax.axhspan(low[0], high[0], color=color, alpha=0.12, linewidth=0, zorder=0)
            line.set_label(f"{env} / {agent}")
            continue
        xs = np.array([axis.positions[p] for p in part.point], dtype=float)
        yerr = np.vstack([np.clip(mean - low, 0, None), np.clip(high - mean, 0, None)])
        drawn = ax.errorbar(
            xs, mean, yerr=yerr, color=color, linestyle=style, marker=marker,
            markersize=5, capsize=2.5, linewidth=1.4, label=f"{env} / {agent}",
        )  # fmt: skip
        drawn.lines[0].set_gid(series_gid("sweep", env, agent))  # the data line
        # envs side by side at each point: the drawing offset (in inches) once the data
        # limits are taken, so the data stay the swept values
        dodge = (envs.index(env) - (len(envs) - 1) / 2) * DODGE_INCHES
        shift = ax.transData + ScaledTranslation(dodge, 0, fig.dpi_scale_trans)
        for artist in (drawn.lines[0], *drawn.lines[1], *drawn.lines[2]):
            artist.set_transform(shift)
    _set_sweep_xaxis(ax, axis)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, alpha=0.3, linewidth=0.6)
    _style_axes(ax)
    return fig


def sweep_figure(
    summary: pd.DataFrame,
    metrics: Sequence[str] = ("ext_return", "success", "decisions", "steps"),
    axes=None,
    *,
    same=None,
    seeds=None,
    episodes=None,
    sweep_points=None,
) -> Figure:
    """``plot_sweep`` of each metric, one panel per metric; legend (agents by colour, envs
    by line style and marker) and caption (``captions``)."""
    axis = sweep_axis(summary)
    n_points = summary.point.nunique()
    width = (
        max(4.8, 1.6 + 0.5 * min(n_points, 3 * MAX_TICK_LABELS))
        if axis and not axis.numeric
        else 5.2
    )
    colors = agent_colors(summary)
    notes = shared_notes(summary, axis, same_points(summary, same))
    envs = list(dict.fromkeys(summary.env.tolist()))
    sections = [("agent", _agent_entries(list(colors), colors, notes))]
    if len(envs) > 1:
        entries = []
        for i, env in enumerate(envs):
            style, marker = point_style(i)
            entries.append((env, Line2D([], [], color="0.3", linestyle=style, marker=marker)))
        sections.append(("env", entries))
    title = f"Final greedy policy against {axis.title if axis else 'the sweep point'}"
    title += points_note(summary, sweep_points)
    facts = {"seeds": _seeds_of(summary, seeds), "episodes": episodes}
    plot = _with(plot_sweep, same=same)
    return _metric_panels(
        summary, list(metrics), plot, axes, width, title, sections, captions("sweep", **facts)
    )


# ---------------------------------------------------------------------- grid maps


def map_cells(visits: pd.DataFrame) -> tuple[tuple[str, ...], np.ndarray]:
    """(grid rows, (S,) stochastic flags) of one group's rows of visits.csv."""
    rows = visits.sort_values("state")
    h, w = int(rows["row"].max()) + 1, int(rows["col"].max()) + 1
    cells = rows["cell"].astype(str).to_numpy().reshape(h, w)
    return tuple("".join(r) for r in cells), rows["stochastic"].to_numpy(dtype=bool)


#: Cell kinds in the order of their codes in ``map_codes``.
CELL_KINDS = tuple(CELL_COLORS)


def map_codes(grid: Sequence[str], stochastic: np.ndarray) -> np.ndarray:
    """(H, W) int: each cell's index into ``CELL_KINDS``."""
    h, w = len(grid), len(grid[0])
    return np.array(
        [
            [CELL_KINDS.index(cell_kind(grid[r][c], bool(stochastic[r * w + c]))) for c in range(w)]
            for r in range(h)
        ]
    )


def _cells(ax: Axes, values, **kwargs):
    """A QuadMesh with one quad per cell, (0, 0) top left (cheap to draw, unlike an
    upsampled image)."""
    h, w = np.shape(values)
    return ax.pcolormesh(
        np.arange(w + 1) - 0.5, np.arange(h + 1) - 0.5, values, shading="flat", **kwargs
    )


def _draw_map(ax: Axes, grid: Sequence[str], stochastic: np.ndarray) -> None:
    cmap = ListedColormap([CELL_COLORS[k] for k in CELL_KINDS])
    mesh = _cells(ax, map_codes(grid, stochastic), cmap=cmap, vmin=-0.5, vmax=len(CELL_KINDS) - 0.5)
    mesh.set_gid("map")
    _grid_lines(ax, len(grid), len(grid[0]))


def _grid_lines(ax: Axes, h: int, w: int) -> None:
    ax.hlines(np.arange(h + 1) - 0.5, -0.5, w - 0.5, color="0.75", linewidth=0.6)
    ax.vlines(np.arange(w + 1) - 0.5, -0.5, h - 0.5, color="0.75", linewidth=0.6)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")


def _markers(ax: Axes, grid: Sequence[str]) -> None:
    for r, row in enumerate(grid):
        for c, ch in enumerate(row):
            if ch in "SG":
                ax.text(
                    c + 0.42, r + 0.42, ch, ha="right", va="bottom", fontsize=MAP_FONT,
                    fontweight="bold", color="0.1", gid="marker",
                    path_effects=[withStroke(linewidth=2.2, foreground="white")],
                )  # fmt: skip


def decision_path(grid: Sequence[str], state: int, action: int, executed: int) -> int:
    """Cells moved by repeating ``action`` ``executed`` times from ``state`` on ``grid``.

    The nominal path: a step off the grid or into ``#`` stays in place; entering a pit or
    a goal ends the walk. On stochastic cells a slip can make the real path differ.
    """
    h, w = len(grid), len(grid[0])
    r, c = divmod(int(state), w)
    dr, dc = ACTION_DELTAS[int(action)]
    moved = 0
    for _ in range(int(executed)):
        nr, nc = r + dr, c + dc
        if not (0 <= nr < h and 0 <= nc < w) or grid[nr][nc] == "#":
            break  # every further repetition bumps into the same wall
        r, c, moved = nr, nc, moved + 1
        if grid[r][c] in "PG":
            break
    return moved


def plot_trajectories(
    grid: Sequence[str],
    records: np.ndarray,
    stochastic: np.ndarray | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    color: str = TRAJECTORY_COLOR,
    show_k: bool = True,
) -> Figure:
    """Recorded greedy decisions on a grid map.

    Pits are black, walls grey, stochastic cells light blue, the goal pale yellow and
    marked "G", the start marked "S". Each distinct decision (state, action, steps
    executed) is one arrow from its state along the action's direction across the cells
    it moved through (``decision_path``); a decision that only bumped into a wall is a
    short arrow towards it. An arrow is the more opaque the more often that decision was
    taken; a dot marks each state where a decision was made; the chosen k (several:
    "5/7") is written on arrows with k above 1.

    Args:
        grid: the map's rows over ``S G P . ~ #``.
        records: (R, 5) int (episode, state, action, k, steps executed).
        stochastic: (S,) bool, the cells whose actions can slip; default: the ``~`` cells.

    Raises:
        ValueError: records with states or actions outside the map.
    """
    h, w = len(grid), len(grid[0])
    records = np.asarray(records, dtype=np.int64).reshape(-1, 5)
    if records.size and (records[:, 1].min() < 0 or records[:, 1].max() >= h * w):
        raise ValueError(f"records hold states outside the {h}x{w} grid")
    if records.size and (records[:, 2].min() < 0 or records[:, 2].max() >= len(ACTION_DELTAS)):
        raise ValueError("records hold actions outside UP, DOWN, LEFT, RIGHT (0..3)")
    if stochastic is None:
        stochastic = np.array([ch == "~" for ch in "".join(grid)])
    fig, ax = _new_axes(ax, (0.62 * w + 0.8, 0.62 * h + 0.9))
    _draw_map(ax, grid, np.asarray(stochastic, dtype=bool))
    _markers(ax, grid)
    counts = Counter(map(tuple, records[:, [1, 2, 4]].tolist()))
    chosen: dict[tuple, set[int]] = {}
    for state, action, k, executed in records[:, 1:].tolist():
        chosen.setdefault((state, action, executed), set()).add(k)
    most = max(counts.values(), default=1)
    lane = 0.12  # sideways offset: UP left of centre, DOWN right, LEFT above, RIGHT below
    offsets = {0: (-lane, 0.0), 1: (lane, 0.0), 2: (0.0, -lane), 3: (0.0, lane)}
    tails = []
    for (state, action, executed), n in sorted(counts.items()):
        r, c = divmod(state, w)
        dr, dc = ACTION_DELTAS[action]
        ox, oy = offsets[action]
        moved = decision_path(grid, state, action, executed)
        alpha = min(1.0, 0.2 + 0.8 * n / most)
        length = moved - 0.18 if moved else 0.3  # stop short of the next arrow's tail
        start = (c + ox, r + oy)
        end = (c + ox + dc * length, r + oy + dr * length)
        ax.add_patch(
            FancyArrowPatch(
                start,
                end,
                arrowstyle="-|>",
                mutation_scale=9,
                linewidth=1.6,
                color=color,
                alpha=alpha,
                shrinkA=0,
                shrinkB=0,
                gid="decision",
            )  # fmt: skip
        )
        tails.append((*start, alpha))
        ks = sorted(chosen[(state, action, executed)])
        if show_k and moved and ks[-1] > 1:
            along = 0.6 if moved == 1 else moved // 2
            mid = start[0] + dc * along, start[1] + dr * along
            ax.text(
                *mid, "/".join(map(str, ks)), ha="center", va="center", fontsize=MAP_FONT,
                color=color, fontweight="bold", gid="skip", alpha=max(alpha, 0.6),
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": color, "lw": 0.6},
            )  # fmt: skip
    if tails:
        xs, ys, alphas = zip(*tails, strict=True)
        ax.scatter(xs, ys, s=9, color=color, alpha=np.asarray(alphas), zorder=3, linewidths=0)
    shown = len(np.unique(records[:, 0]))
    ax.set_title(
        title if title is not None else f"{len(records)} decisions in {shown} greedy episodes",
        fontsize=TITLE_FONT,
    )
    return fig


def plot_visits(
    grid: Sequence[str],
    visits: np.ndarray,
    ax: Axes | None = None,
    title: str | None = None,
    colorbar: bool = True,
    vmax: float | None = None,
) -> Figure:
    """State visits on a grid map as a colour-mapped heatmap (``VISITS_CMAP``; walls
    grey, pits hatched, unvisited cells white); the counts are in visits.csv.

    Args:
        visits: (S,) visit counts, S = the map's cells in row-major order.
        colorbar: draw the panel's colour bar.
        vmax: the count of the darkest colour; default: the largest count.

    Raises:
        ValueError: ``visits`` of the wrong shape.
    """
    h, w = len(grid), len(grid[0])
    visits = np.asarray(visits, dtype=float)
    if visits.shape != (h * w,):
        raise ValueError(f"visits must have shape ({h * w},) for a {h}x{w} grid")
    fig, ax = _new_axes(ax, (0.62 * w + 1.4, 0.62 * h + 0.9))
    walls = np.array([ch == "#" for ch in "".join(grid)]).reshape(h, w)
    counts = np.ma.masked_where(walls | (visits.reshape(h, w) == 0), visits.reshape(h, w))
    cmap = colormaps[VISITS_CMAP].with_extremes(bad=(1.0, 1.0, 1.0))
    top = max(1.0, float(visits.max()) if vmax is None else float(vmax))
    image = _cells(ax, counts, cmap=cmap, vmin=0, vmax=top)
    image.set_gid("visits")
    if walls.any():
        wall = _cells(
            ax, np.ma.masked_where(~walls, np.ones((h, w))), cmap="gray", vmin=0, vmax=1.6
        )
        wall.set_gid("walls")
    for s in (i for i, ch in enumerate("".join(grid)) if ch == "P"):
        r, c = divmod(s, w)
        ax.add_patch(
            Rectangle(
                (c - 0.5, r - 0.5),
                1,
                1,
                fill=False,
                hatch="////",
                edgecolor="0.1",
                linewidth=0,
                gid="pit",
            )  # fmt: skip
        )
    _grid_lines(ax, h, w)
    _markers(ax, grid)
    if colorbar:
        bar = fig.colorbar(image, ax=ax, shrink=0.8, label="visits")
        bar.ax.tick_params(labelsize=TICK_FONT)
    ax.set_title(title if title is not None else "state visits", fontsize=TITLE_FONT)
    return fig


def visits_mesh(ax: Axes):
    """The heatmap ``plot_visits`` drew into ``ax`` (its ``get_array()``: (H, W) counts,
    masked where zero or a wall)."""
    return next(c for c in ax.collections if c.get_gid() == "visits")


#: Column headings of ``trajectories_figure``.
TRAJECTORY_HEADINGS = {
    "decisions": "greedy decisions (k > 1 on the arrow)",
    "final": "visits: final greedy episodes",
    "train": "visits: epsilon-greedy training",
}


def trajectories_figure(
    trajectories: pd.DataFrame,
    visits: pd.DataFrame,
    env: str,
    axes=None,
    *,
    same=None,
    seeds=None,
    recorded=None,
    train_episodes=None,
    sweep_points=None,
) -> Figure:
    """One env's median-seed panels, a row per drawn (point, agent) series of visits.csv
    (``same_points``: a series whose runs are the same at every point once): the recorded
    final greedy decisions (``plot_trajectories``, arrows in the agent's colour), the
    visits of those episodes and, where visits.csv has them, the visits during training
    (``plot_visits``); three panels a row at most, column headings on top, the series
    named at the left (with the sweep points whose runs it stands for). Heatmaps of one
    source share one colour scale, its bar under the column; under the decisions, the key
    of their opacity. The title says when visits.csv holds fewer than ``sweep_points``
    points; a caption below (``captions``)."""
    vis = visits[visits.env == env]
    final = vis[vis.source == "final"]
    stands = same_points(final, same)
    keys = [(p, a) for (p, _, a) in stands]
    if not keys:
        raise ValueError(f"visits.csv has no final-greedy rows for env {env!r}")
    first = final[(final.point == keys[0][0]) & (final.agent == keys[0][1])]
    grid, stochastic = map_cells(first)
    h, w = len(grid), len(grid[0])
    sources = [s for s in ("final", "train") if (vis.source == s).any()]
    ncols = 1 + len(sources)
    cell = float(np.clip(3.3 / w, 0.16, 0.7))
    panel_w, panel_h = w * cell, h * cell
    size = (0.9 + ncols * (panel_w + 0.3), 2.0 + len(keys) * (panel_h + 0.25))
    fig, panels = _panel_grid(None, axes, (len(keys), ncols), size)
    traj = trajectories[trajectories.env == env]
    colors = agent_colors(final)
    axis = sweep_axis(final)
    tops = {src: max(1.0, float(vis[vis.source == src].visits.max())) for src in sources}
    meshes: dict[str, list] = {src: [] for src in sources}
    for i, (point, agent) in enumerate(keys):
        group = vis[(vis.point == point) & (vis.agent == agent)]
        seed = int(group["seed"].iloc[0])
        rec = traj[(traj.point == point) & (traj.agent == agent)]
        records = rec[["episode", "state", "action", "k", "executed"]].to_numpy(dtype=np.int64)
        where = _stands_for(same, env, agent, point, sweep_points)
        if where is None:
            where = axis.name(stands[(point, env, agent)]) if axis is not None else ""
        left = panels[i, 0]
        plot_trajectories(
            grid, records, stochastic, ax=left, title="", color=colors[agent],
        )  # fmt: skip
        name = f"{agent}\n{where}\nseed {seed}" if where else f"{agent}\nseed {seed}"
        left.set_ylabel(name, fontsize=LABEL_FONT, rotation=0, ha="right", va="center")
        for j, source in enumerate(sources, start=1):
            counts = group[group.source == source].sort_values("state")["visits"].to_numpy()
            ax = panels[i, j]
            plot_visits(grid, counts, ax=ax, title="", colorbar=False, vmax=tops[source])
            meshes[source].append(ax)
    headings = ["decisions", *sources]
    chars = max(16, int(panel_w * 72 / (TITLE_FONT * 0.52)))  # per line of a heading
    for j, heading in enumerate(headings):
        text = textwrap.fill(TRAJECTORY_HEADINGS[heading], chars)
        panels[0, j].set_title(text, fontsize=TITLE_FONT)
    key = fig.colorbar(
        ScalarMappable(Normalize(0, 1), ListedColormap(OPACITY_RAMP)), ax=list(panels[:, 0]),
        location="bottom", shrink=0.85, aspect=25, pad=0.02,
    )  # fmt: skip
    key.set_label(
        textwrap.fill("how often a decision was taken (opacity)", chars),
        fontsize=LABEL_FONT,
    )
    key.set_ticks([0, 1], labels=["rarely", "most often"])
    key.ax.tick_params(labelsize=TICK_FONT)
    for axes_of in meshes.values():  # one colour scale per source, under its column
        bar = fig.colorbar(
            visits_mesh(axes_of[0]), ax=axes_of, location="bottom", shrink=0.85,
            aspect=25, pad=0.02,
        )  # fmt: skip
        bar.set_label("visits per cell", fontsize=LABEL_FONT)
        bar.ax.tick_params(labelsize=TICK_FONT)
    title = f"{env}: the median seed of each agent"
    shown = list(dict.fromkeys(final.point))
    if sweep_points and shown != [""] and len(shown) < sweep_points:
        title += f", at {', '.join(shown)} ({len(shown)} of {sweep_points} sweep points)"
    fig.suptitle(title, fontsize=SUPTITLE_FONT)
    if axes is None:
        facts = {"seeds": seeds, "recorded": recorded, "train_episodes": train_episodes}
        add_caption(fig, captions("trajectories", **facts))
    return fig


def _stands_for(same, env: str, agent: str, point: str, sweep_points) -> str | None:
    """The row name of a trajectory series whose runs ``same`` says are those of other
    points too ("same runs at every point", or at the points named); None otherwise."""
    for e, a, points in same or ():
        if e == env and a == agent and point in points:
            if sweep_points and len(points) == sweep_points:
                return f"same runs at\n{EVERY_POINT}"
            return "same runs at\n" + textwrap.fill(", ".join(points), 24)
    return None


def median_seed(returns: np.ndarray, decisions: np.ndarray) -> int:
    """Index of the seed whose final mean return is closest to the median over seeds;
    ties go to the fewest mean final decisions, then the lowest index."""
    returns = np.asarray(returns, dtype=np.float64)
    decisions = np.asarray(decisions, dtype=np.float64)
    if returns.size == 0:
        raise ValueError("median_seed: no seeds")
    distance = np.round(np.abs(returns - np.median(returns)), 12)  # rounding ties are ties
    return int(np.lexsort((np.arange(returns.size), decisions, distance))[0])


# ------------------------------------------------------------ aggregates across tasks

#: How ``plot_aggregate_intervals`` names the statistics of ``beyond.aggregate_table``.
AGGREGATE_LABELS = {"iqm": "IQM", "mean": "mean", "median": "median"}


def _interval_rows(ax: Axes, labels, values, lows, highs, colors, digits: int = 2) -> None:
    """One row per label, top to bottom: a translucent bar over the CI, a dark tick at
    the estimate, and the value right of the axes."""
    n = len(labels)
    ys = np.arange(n)[::-1]
    for y, v, lo, hi, color, label in zip(ys, values, lows, highs, colors, labels, strict=True):
        bars = ax.barh(y, hi - lo, left=lo, height=0.55, color=color, alpha=0.75, linewidth=0)
        for bar in bars:
            bar.sticky_edges.x.clear()
            bar.set_gid(series_gid("interval", label))
        ax.plot([v, v], [y - 0.3, y + 0.3], color="0.1", linewidth=1.6, solid_capstyle="butt")
        ax.annotate(
            f"{v:.{digits}f}", (1.0, y), xycoords=("axes fraction", "data"), xytext=(6, 0),
            textcoords="offset points", ha="left", va="center", fontsize=TICK_FONT,
            color="0.2",
        )  # fmt: skip
    ax.set_yticks(ys, labels)
    ax.tick_params(labelsize=TICK_FONT)
    ax.set_ylim(-0.6, n - 0.4)
    ax.tick_params(axis="y", length=0)
    ax.grid(True, axis="x", alpha=0.3, linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)


def _point_labels(table: pd.DataFrame, names: Sequence[str]) -> list[str]:
    """``names`` (one per row), with the row's sweep point where a table has several."""
    if "point" not in table.columns or table["point"].nunique() < 2:
        return list(names)
    return [f"{n} ({p})" for n, p in zip(names, table["point"], strict=True)]


def plot_profiles(
    profiles: pd.DataFrame,
    ax: Axes | None = None,
    title: str | None = None,
    caption: str | None = None,
) -> Figure:
    """Performance profiles from ``beyond.profile_table``: per agent (and sweep point,
    by line style, where the table has several), the fraction of runs whose normalised
    score exceeds tau (``fraction`` against ``tau``), with its 95% band; a dotted line at
    1, the DP optimum. ``caption``: drawn under a new figure."""
    colors = agent_colors(profiles)
    points = list(dict.fromkeys(profiles["point"])) if "point" in profiles else [""]
    by = ["point", "agent"] if len(points) > 1 else ["agent"]
    new = ax is None
    fig, ax = _new_axes(ax, (7.4, 4.2))
    for key, part in profiles.groupby(by, sort=False):
        point, agent = key if len(by) == 2 else ("", key[0] if isinstance(key, tuple) else key)
        style = point_style(points.index(point))[0] if len(points) > 1 else "-"
        tau = part["tau"].to_numpy(dtype=float)
        ax.fill_between(
            tau, part["ci_low"].to_numpy(dtype=float), part["ci_high"].to_numpy(dtype=float),
            color=colors[agent], alpha=0.2, linewidth=0,
        )  # fmt: skip
        ax.plot(
            tau, part["fraction"].to_numpy(dtype=float), color=colors[agent], linewidth=1.8,
            linestyle=style, label=f"{agent} ({point})" if point else agent,
            gid=series_gid("profile", agent) if not point else series_gid("profile", point, agent),
        )  # fmt: skip
    ax.axvline(1.0, color="0.45", linestyle=":", linewidth=1.0)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(r"normalised score $\tau$ (1 = DP optimum)")
    ax.set_ylabel(r"fraction of runs with score $> \tau$")
    ax.set_title(title or "Performance profiles (95% CI)")
    ax.grid(True, alpha=0.3, linewidth=0.6)
    _style_axes(ax)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=LEGEND_FONT, frameon=False)
    if new and caption:
        add_caption(fig, caption)
    return fig


def plot_aggregate_intervals(
    table: pd.DataFrame,
    ax: Axes | None = None,
    metric: str = "iqm",
    tasks: str | None = "all",
    title: str | None = None,
    caption: str | None = None,
) -> Figure:
    """Point estimate and 95% CI of one aggregate per agent (``beyond.aggregate_table``
    rows of the task subset ``tasks``; "agent (point)" where it has several sweep
    points), as horizontal intervals in the agent's colour. ``caption``: drawn under a
    new figure."""
    rows = table[table["tasks"] == tasks] if tasks is not None else table
    if rows.empty:
        raise ValueError(f"the table has no rows for tasks={tasks!r}")
    colors = agent_colors(rows)
    labels = _point_labels(rows, list(rows["agent"]))
    new = ax is None
    fig, ax = _new_axes(ax, (5.6, 1.6 + 0.42 * len(labels)))
    _interval_rows(
        ax, labels, rows[metric].to_numpy(dtype=float),
        rows[f"{metric}_ci_low"].to_numpy(dtype=float),
        rows[f"{metric}_ci_high"].to_numpy(dtype=float), [colors[a] for a in rows["agent"]],
    )  # fmt: skip
    short = AGGREGATE_LABELS.get(metric, metric)
    ax.set_xlabel(f"{short} of normalised score (1 = DP optimum)")
    ax.margins(x=0.08)
    ax.set_title(title or f"{short} ({tasks} tasks), 95% CI")
    _style_axes(ax)
    if new and caption:
        add_caption(fig, caption)
    return fig


def plot_improvement(
    table: pd.DataFrame,
    ax: Axes | None = None,
    tasks: str | None = "all",
    title: str | None = None,
    caption: str | None = None,
) -> Figure:
    """P(reference > X) with 95% CIs (``beyond.improvement_table`` rows of ``tasks``), one
    row per other agent X ("X (point)" where the table has several sweep points) in its
    colour, a dashed line at 0.5. ``caption``: drawn under a new figure."""
    rows = table[table["tasks"] == tasks] if tasks is not None else table
    references = list(dict.fromkeys(rows["reference"].tolist()))
    if len(references) != 1:
        raise ValueError(f"plot_improvement draws one reference, got {references}")
    reference = references[0]
    agents = list(dict.fromkeys(rows["other"].tolist()))
    kinds = dict(zip(rows["other"], rows.get("other_kind", [None] * len(rows)), strict=True))
    ref_kind = rows["reference_kind"].iloc[0] if "reference_kind" in rows else None
    colors = series_colors([reference, *agents], [ref_kind, *(kinds.get(a) for a in agents)])
    labels = _point_labels(rows, list(rows["other"]))
    new = ax is None
    fig, ax = _new_axes(ax, (5.6, 1.6 + 0.42 * len(labels)))
    ax.axvline(0.5, color="0.35", linestyle="--", linewidth=1.0, zorder=1)
    _interval_rows(
        ax, labels, rows["probability"].to_numpy(dtype=float),
        rows["probability_ci_low"].to_numpy(dtype=float),
        rows["probability_ci_high"].to_numpy(dtype=float), [colors[a] for a in rows["other"]],
    )  # fmt: skip
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel(f"P({reference} > X)")
    ax.set_ylabel("X")
    ax.set_title(title or f"Probability of improvement ({tasks} tasks), 95% CI")
    _style_axes(ax)
    if new and caption:
        add_caption(fig, caption)
    return fig
