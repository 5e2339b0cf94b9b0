"""Plot functions over the published frames: each figure draws a CSV that sits beside it.

- ``curves_figure`` / ``plot_curves``: learning curves with CI bands from curves.csv,
  one column per env, one row per metric.
- ``final_figure`` / ``plot_final``: final greedy metrics with CIs from summary.csv.
- ``sweep_figure`` / ``plot_sweep``: each metric against the sweep point (summary.csv).
- ``plot_trajectories``, ``plot_visits``, ``trajectories_figure``: the median seed's
  recorded greedy decisions and its state-visit heatmap on a grid map, from
  trajectories.csv and visits.csv (which carry the map's cells).
- ``plot_profiles``, ``plot_aggregate_intervals``, ``plot_improvement``: aggregates across
  many envs (beyond.py's tables).

Every plot function takes ``ax=None`` (``axes=None`` for several panels), draws into a new
``matplotlib.figure.Figure`` when none is given, and returns the figure; saving it is the
caller's job. No pyplot state is touched. Every colour comes from ``series_colors``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Rectangle

from sensecost.envs.actions import ACTION_DELTAS

DPI = 100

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
#: The colour table: the colour of each agent kind; agents of a kind already drawn, and
#: sweep points, take the next unused entry of ``FALLBACK_COLORS``.
KIND_COLORS = {
    "q": OKABE_ITO["orange"],
    "skip": OKABE_ITO["bluish green"],
    "fixed": OKABE_ITO["blue"],
    "temporl": OKABE_ITO["vermillion"],
    "amrl": OKABE_ITO["reddish purple"],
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
#: Sequential colormap of sweep points (in their order), and the part of it used.
SWEEP_CMAP = "viridis"
SWEEP_RANGE = (0.0, 0.85)
#: Colormap of the state-visit heatmaps.
VISITS_CMAP = "magma_r"
LINESTYLES = ("-", "--", ":", "-.")
#: Sweep points named on the x axis of ``plot_sweep`` (more are numbered).
MAX_TICK_LABELS = 12

#: Axis label of each metric.
METRIC_LABELS = {
    "ext_return": "return (extrinsic)",
    "total_return": "return (extrinsic + intrinsic)",
    "decisions": "decisions per episode",
    "observations": "observations per episode",
    "steps": "environment steps per episode",
    "success": "goal reached (fraction)",
    "episodes_to_50": "episodes to 50% of the DP return",
    "episodes_to_90": "episodes to 90% of the DP return",
}
#: Map cell colours (RGB in 0..1).
CELL_COLORS = {
    "free": (1.0, 1.0, 1.0),
    "stochastic": (0.80, 0.91, 0.97),  # light blue
    "pit": (0.0, 0.0, 0.0),
    "wall": (0.62, 0.62, 0.62),
    "goal": (0.99, 0.95, 0.70),  # pale Okabe-Ito yellow
    "start": (0.90, 0.90, 0.90),
}
TRAJECTORY_COLOR = OKABE_ITO["vermillion"]  # high contrast on white, blue, grey and black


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


def sweep_colors(n: int) -> list:
    """``n`` colours along ``SWEEP_CMAP`` for sweep points in their given order."""
    cmap = colormaps[SWEEP_CMAP]
    lo, hi = SWEEP_RANGE
    return [cmap(v) for v in np.linspace(lo, hi, n)] if n > 1 else [cmap(lo)]


def _new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.get_figure(root=True), ax
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    return fig, fig.add_subplot()


def _legend_columns(labels: Sequence[str], width_in: float) -> int:
    """Legend columns that fit ``width_in`` inches (about 0.075 in per character)."""
    per_entry = 0.6 + 0.075 * max((len(label) for label in labels), default=1)
    return max(1, min(len(labels), int(width_in / per_entry)))


def _kinds(frame: pd.DataFrame) -> dict[str, str | None]:
    """agent -> kind from a frame's ``agent`` and ``kind`` columns."""
    if "kind" not in frame.columns:
        return {}
    return dict(zip(frame["agent"], frame["kind"], strict=True))


def series(frame: pd.DataFrame) -> list[tuple[str, str]]:
    """The (point, agent) series of a frame, in order of appearance."""
    return list(dict.fromkeys(zip(frame["point"], frame["agent"], strict=True)))


def series_styles(frame: pd.DataFrame) -> dict[tuple[str, str], tuple[str, object, str]]:
    """(legend label, colour, linestyle) of each (point, agent) series of a frame.

    Without sweep points the colour is the agent's (``series_colors``). With points, the
    colour is the point's along ``SWEEP_CMAP``, the line style the agent's, and the label
    ``point`` or ``point (agent)`` when there are several agents.
    """
    keys = series(frame)
    points = list(dict.fromkeys(p for p, _ in keys))
    agents = list(dict.fromkeys(a for _, a in keys))
    if points == [""]:
        kinds = _kinds(frame)
        colors = series_colors(agents, [kinds.get(a) for a in agents])
        return {(p, a): (a, colors[a], "-") for p, a in keys}
    pcolors = dict(zip(points, sweep_colors(len(points)), strict=True))
    out = {}
    for p, a in keys:
        label = f"{p} ({a})" if len(agents) > 1 else p
        out[(p, a)] = (label, pcolors[p], LINESTYLES[agents.index(a) % len(LINESTYLES)])
    return out


def _figure_legend(fig: Figure, handles: dict[str, Line2D]) -> None:
    if not handles:
        return
    ncols = _legend_columns(list(handles), fig.get_size_inches()[0])
    fig.legend(
        list(handles.values()),
        list(handles),
        loc="outside lower center",
        ncols=ncols,
        frameon=False,
    )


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


def series_gid(kind: str, *labels: str) -> str:
    """The gid of a drawn series: ``kind`` and its labels, joined by "|" (tests and
    readers find a figure's data by it)."""
    return "|".join((kind, *labels))


# ----------------------------------------------------------------------- learning curves


def plot_curves(
    curves: pd.DataFrame,
    env: str,
    metric: str = "ext_return",
    source: str = "train",
    ax: Axes | None = None,
    title: str | None = None,
    legend: bool = True,
) -> Figure:
    """One env's learning curves of ``metric``: a line per (point, agent) series of the
    curves frame (``mean`` against ``episode``) and its band (``ci_low`` .. ``ci_high``).

    Raises:
        ValueError: no rows for (env, source, metric).
    """
    rows = curves[(curves.env == env) & (curves.source == source) & (curves.metric == metric)]
    if rows.empty:
        raise ValueError(f"curves have no rows for env {env!r}, {source} {metric}")
    styles = series_styles(curves[curves.env == env])
    fig, ax = _new_axes(ax, (6.4, 4.0))
    for (point, agent), part in rows.groupby(["point", "agent"], sort=False):
        label, color, linestyle = styles[(point, agent)]
        x = part["episode"].to_numpy(dtype=float)
        ax.fill_between(
            x, part["ci_low"].to_numpy(dtype=float), part["ci_high"].to_numpy(dtype=float),
            color=color, alpha=0.2, linewidth=0,
        )  # fmt: skip
        ax.plot(
            x, part["mean"].to_numpy(dtype=float), color=color, linestyle=linestyle,
            linewidth=1.6, label=label, gid=series_gid("curve", point, agent),
        )  # fmt: skip
    ax.set_xlabel("training episode" if source == "train" else "training episodes (greedy eval)")
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.set_title(env if title is None else title)
    ax.grid(True, alpha=0.3, linewidth=0.6)
    ax.margins(x=0.01)
    if legend:
        ax.legend(loc="best", fontsize="small", framealpha=0.85)
    return fig


def curves_figure(
    curves: pd.DataFrame,
    envs: Sequence[str] | None = None,
    metrics: Sequence[str] = ("ext_return", "decisions", "steps"),
    source: str = "train",
    axes=None,
) -> Figure:
    """Learning curves, one column per env and one row per metric, one legend below."""
    envs = list(dict.fromkeys(curves.env)) if envs is None else list(envs)
    metrics = list(metrics)
    fig, grid = _panel_grid(
        None, axes, (len(metrics), len(envs)), (0.6 + 3.4 * len(envs), 0.9 + 2.6 * len(metrics))
    )
    handles: dict[str, Line2D] = {}
    for col, env in enumerate(envs):
        for row, metric in enumerate(metrics):
            ax = grid[row, col]
            plot_curves(
                curves, env, metric, source, ax=ax, title=env if row == 0 else "", legend=False
            )
            for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(label, handle)
            if row < len(metrics) - 1:
                ax.set_xlabel("")
            if col > 0:
                ax.set_ylabel("")
    _figure_legend(fig, handles)
    return fig


# ---------------------------------------------------------------------- final metrics


def plot_final(summary: pd.DataFrame, metric: str = "ext_return", ax: Axes | None = None) -> Figure:
    """Grouped bars of a summary metric: a group per env, a bar per (point, agent) series,
    with its 95% CI (``metric_ci_low`` .. ``metric_ci_high``) as an error bar."""
    envs = list(dict.fromkeys(summary.env))
    styles = series_styles(summary)
    keys = list(styles)
    fig, ax = _new_axes(ax, (max(4.5, 1.6 + 0.5 * len(envs) * max(1, len(keys)) ** 0.5), 3.6))
    width = 0.8 / max(1, len(keys))
    low_col, high_col = f"{metric}_ci_low", f"{metric}_ci_high"
    for i, (point, agent) in enumerate(keys):
        label, color, _ = styles[(point, agent)]
        part = summary[(summary.point == point) & (summary.agent == agent)]
        xs = np.array([envs.index(e) for e in part.env], dtype=float)
        xs += (i - (len(keys) - 1) / 2) * width
        mean = part[metric].to_numpy(dtype=float)
        low = part[low_col].to_numpy(dtype=float) if low_col in part else mean
        high = part[high_col].to_numpy(dtype=float) if high_col in part else mean
        bars = ax.bar(xs, mean, width * 0.92, color=color, label=label, zorder=2)
        for bar, env in zip(bars, part.env, strict=True):
            bar.set_gid(series_gid("bar", point, env, agent))
        yerr = np.vstack([np.clip(mean - low, 0, None), np.clip(high - mean, 0, None)])
        ax.errorbar(xs, mean, yerr=yerr, fmt="none", ecolor="0.2", capsize=2, lw=0.9, zorder=3)
    ax.set_xticks(range(len(envs)), [e.replace("-", "\n", 1) for e in envs], fontsize=7)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, axis="y", alpha=0.3, linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    return fig


def final_figure(
    summary: pd.DataFrame,
    metrics: Sequence[str] = ("ext_return", "success", "decisions", "steps"),
    axes=None,
) -> Figure:
    """``plot_final`` of each metric, one panel per metric (a 2 x 2 grid for four), with
    the final greedy policies' mean over seeds and 95% CI."""
    n_envs = summary.env.nunique()
    width = max(4.5, 1.6 + 0.5 * n_envs * max(1, len(series(summary))) ** 0.5)
    return _metric_panels(
        summary, list(metrics), plot_final, axes, width, 0.9,
        "Final greedy policy: mean over seeds, 95% CI",
    )  # fmt: skip


# ----------------------------------------------------------------------------- sweeps


def plot_sweep(summary: pd.DataFrame, metric: str = "ext_return", ax: Axes | None = None) -> Figure:
    """A summary metric against the sweep point: x = the points in order (labelled by
    their values), a line with 95% CI error bars per (env, agent)."""
    points = list(dict.fromkeys(summary.point))
    keys = list(dict.fromkeys(zip(summary.env, summary.agent, strict=True)))
    envs = list(dict.fromkeys(e for e, _ in keys))
    agents = list(dict.fromkeys(a for _, a in keys))
    kinds = _kinds(summary)
    colors = series_colors(agents, [kinds.get(a) for a in agents])
    markers = ("o", "s", "^", "D", "v", "P", "X", "*")
    fig, ax = _new_axes(ax, (max(4.5, 1.5 + 0.8 * len(points)), 3.6))
    for env, agent in keys:
        part = summary[(summary.env == env) & (summary.agent == agent)]
        xs = np.array([points.index(p) for p in part.point], dtype=float)
        mean = part[metric].to_numpy(dtype=float)
        low_col, high_col = f"{metric}_ci_low", f"{metric}_ci_high"
        low = part[low_col].to_numpy(dtype=float) if low_col in part else mean
        high = part[high_col].to_numpy(dtype=float) if high_col in part else mean
        label = f"{env} / {agent}" if len(envs) > 1 else agent
        style = LINESTYLES[envs.index(env) % len(LINESTYLES)]
        marker = markers[envs.index(env) % len(markers)]
        yerr = np.vstack([np.clip(mean - low, 0, None), np.clip(high - mean, 0, None)])
        drawn = ax.errorbar(
            xs, mean, yerr=yerr, color=colors[agent], linestyle=style, marker=marker,
            markersize=4, capsize=2, linewidth=1.3, label=label,
        )  # fmt: skip
        drawn.lines[0].set_gid(series_gid("sweep", env, agent))  # the data line
    if len(points) <= MAX_TICK_LABELS:
        ax.set_xticks(range(len(points)), points, rotation=30 if len(points) > 4 else 0, fontsize=7)
    else:  # too many to name: their positions, in the order of summary.csv
        ax.set_xlabel(f"sweep point (1 .. {len(points)}, in the order of summary.csv)")
        ax.set_xticks(range(len(points)), [str(i + 1) for i in range(len(points))], fontsize=5)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, alpha=0.3, linewidth=0.6)
    return fig


def sweep_figure(
    summary: pd.DataFrame,
    metrics: Sequence[str] = ("ext_return", "success", "decisions", "steps"),
    axes=None,
) -> Figure:
    """``plot_sweep`` of each metric, one panel per metric, one legend below."""
    width = max(4.5, 1.5 + 0.8 * summary.point.nunique())
    return _metric_panels(
        summary, list(metrics), plot_sweep, axes, width, 1.2,
        "Final greedy policy against the sweep point: mean over seeds, 95% CI",
    )  # fmt: skip


def _metric_panels(summary, metrics, plot, axes, width, top, title) -> Figure:
    """``plot(summary, metric, ax=...)`` for each metric, in a grid of two columns (one for
    a single metric) of panels ``width`` inches wide plus ``top`` inches for the title,
    one legend below for every series drawn, and ``title`` above."""
    ncols = 2 if len(metrics) > 1 else 1
    nrows = -(-len(metrics) // ncols)
    fig, grid = _panel_grid(None, axes, (nrows, ncols), (ncols * width, top + 3.0 * nrows))
    handles: dict[str, object] = {}
    for ax, metric in zip(grid.flat, metrics, strict=False):
        plot(summary, metric, ax=ax)
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    for ax in list(grid.flat)[len(metrics) :]:
        ax.set_visible(False)
    _figure_legend(fig, handles)
    fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------- grid maps


def map_cells(visits: pd.DataFrame) -> tuple[tuple[str, ...], np.ndarray]:
    """(grid rows, (S,) stochastic flags) of one group's rows of visits.csv."""
    rows = visits.sort_values("state")
    h, w = int(rows["row"].max()) + 1, int(rows["col"].max()) + 1
    cells = rows["cell"].astype(str).to_numpy().reshape(h, w)
    return tuple("".join(r) for r in cells), rows["stochastic"].to_numpy(dtype=bool)


def _cell_kind(ch: str, stochastic: bool) -> str:
    kind = {"P": "pit", "#": "wall", "G": "goal", "S": "start"}.get(ch, "free")
    if stochastic and kind in ("free", "start"):
        return "stochastic"
    return kind


#: Cell kinds in the order of their codes in ``map_codes``.
CELL_KINDS = tuple(CELL_COLORS)


def map_codes(grid: Sequence[str], stochastic: np.ndarray) -> np.ndarray:
    """(H, W) int: each cell's index into ``CELL_KINDS``."""
    h, w = len(grid), len(grid[0])
    return np.array(
        [
            [
                CELL_KINDS.index(_cell_kind(grid[r][c], bool(stochastic[r * w + c])))
                for c in range(w)
            ]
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
                    c + 0.38, r + 0.38, ch, ha="right", va="bottom", fontsize=8,
                    fontweight="bold", color="0.15", gid="marker",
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
                *mid, "/".join(map(str, ks)), ha="center", va="center", fontsize=6.5,
                color=color, fontweight="bold", gid="skip", alpha=max(alpha, 0.6),
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": color, "lw": 0.6},
            )  # fmt: skip
    if tails:
        xs, ys, alphas = zip(*tails, strict=True)
        ax.scatter(xs, ys, s=9, color=color, alpha=np.asarray(alphas), zorder=3, linewidths=0)
    shown = len(np.unique(records[:, 0]))
    ax.set_title(
        title if title is not None else f"{len(records)} decisions in {shown} greedy episodes",
        fontsize=8,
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
        fig.colorbar(image, ax=ax, shrink=0.8, label="visits")
    ax.set_title(title if title is not None else "state visits", fontsize=8)
    return fig


def visits_mesh(ax: Axes):
    """The heatmap ``plot_visits`` drew into ``ax`` (its ``get_array()``: (H, W) counts,
    masked where zero or a wall)."""
    return next(c for c in ax.collections if c.get_gid() == "visits")


def trajectories_figure(
    trajectories: pd.DataFrame, visits: pd.DataFrame, env: str, axes=None
) -> Figure:
    """One env's median-seed panels, a block per (point, agent) series of visits.csv
    (one block per row; two per row beyond four series): the recorded final greedy
    decisions (``plot_trajectories``), the visits of those episodes, and, where visits.csv
    has them, the visits during training (``plot_visits``). Heatmaps of the same source
    share one colour scale."""
    vis = visits[visits.env == env]
    keys = series(vis[vis.source == "final"])
    if not keys:
        raise ValueError(f"visits.csv has no final-greedy rows for env {env!r}")
    first = vis[(vis.point == keys[0][0]) & (vis.agent == keys[0][1]) & (vis.source == "final")]
    grid, stochastic = map_cells(first)
    h, w = len(grid), len(grid[0])
    sources = [s for s in ("final", "train") if (vis.source == s).any()]
    block = 1 + len(sources)
    per_row = 1 if len(keys) <= 4 else 2
    nrows = -(-len(keys) // per_row)
    size = (per_row * block * (0.62 * w + 1.3), nrows * (0.62 * h + 0.8) + 0.4)
    fig, panels = _panel_grid(None, axes, (nrows, per_row * block), size)
    traj = trajectories[trajectories.env == env]
    what = {"final": "visits, final greedy episodes", "train": "visits, training"}
    tops = {src: max(1.0, float(vis[vis.source == src].visits.max())) for src in sources}
    meshes: dict[str, list] = {src: [] for src in sources}
    for i, (point, agent) in enumerate(keys):
        row, col = divmod(i, per_row)
        group = vis[(vis.point == point) & (vis.agent == agent)]
        seed = int(group["seed"].iloc[0])
        rec = traj[(traj.point == point) & (traj.agent == agent)]
        records = rec[["episode", "state", "action", "k", "executed"]].to_numpy(dtype=np.int64)
        name = f"{point} / {agent}" if point else agent
        left = panels[row, col * block]
        plot_trajectories(grid, records, stochastic, ax=left, title=f"{name}, seed {seed}")
        for j, source in enumerate(sources, start=1):
            counts = group[group.source == source].sort_values("state")["visits"].to_numpy()
            ax = panels[row, col * block + j]
            plot_visits(
                grid, counts, ax=ax, title=f"{name}: {what[source]}", colorbar=False,
                vmax=tops[source],
            )  # fmt: skip
            meshes[source].append(ax)
    for ax in list(panels.flat)[len(keys) * block :]:
        ax.set_visible(False)
    for source, axes_of in meshes.items():  # one colour scale per source
        fig.colorbar(visits_mesh(axes_of[0]), ax=axes_of, shrink=0.8, label=what[source])
    fig.suptitle(f"{env}: the median seed (median final return) of each agent")
    return fig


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
            textcoords="offset points", ha="left", va="center", fontsize=8, color="0.2",
        )  # fmt: skip
    ax.set_yticks(ys, labels)
    ax.set_ylim(-0.6, n - 0.4)
    ax.tick_params(axis="y", length=0)
    ax.grid(True, axis="x", alpha=0.3, linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)


def plot_profiles(
    profiles: pd.DataFrame, ax: Axes | None = None, title: str | None = None
) -> Figure:
    """Performance profiles from ``beyond.profile_table``: per agent, the fraction of runs
    whose normalised score exceeds tau (``fraction`` against ``tau``), with its 95% band;
    a dotted line at 1, the DP optimum."""
    agents = list(dict.fromkeys(profiles.agent))
    colors = series_colors(agents, [_kinds(profiles).get(a) for a in agents])
    fig, ax = _new_axes(ax, (6.4, 3.8))
    for agent, part in profiles.groupby("agent", sort=False):
        tau = part["tau"].to_numpy(dtype=float)
        ax.fill_between(
            tau, part["ci_low"].to_numpy(dtype=float), part["ci_high"].to_numpy(dtype=float),
            color=colors[agent], alpha=0.2, linewidth=0,
        )  # fmt: skip
        ax.plot(
            tau, part["fraction"].to_numpy(dtype=float), color=colors[agent], linewidth=1.8,
            label=agent, gid=series_gid("profile", agent),
        )  # fmt: skip
    ax.axvline(1.0, color="0.45", linestyle=":", linewidth=1.0)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(r"normalised score $\tau$ (1 = DP optimum)")
    ax.set_ylabel(r"fraction of runs with score $> \tau$")
    ax.set_title(title or "Performance profiles (95% CI)")
    ax.grid(True, alpha=0.3, linewidth=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small", frameon=False)
    return fig


def plot_aggregate_intervals(
    table: pd.DataFrame,
    ax: Axes | None = None,
    metric: str = "iqm",
    tasks: str | None = "all",
    title: str | None = None,
) -> Figure:
    """Point estimate and 95% CI of one aggregate per agent (``beyond.aggregate_table``
    rows of the task subset ``tasks``), as horizontal intervals."""
    rows = table[table["tasks"] == tasks] if tasks is not None else table
    if rows.empty:
        raise ValueError(f"the table has no rows for tasks={tasks!r}")
    agents = list(rows["agent"])
    colors = series_colors(agents, [_kinds(rows).get(a) for a in agents])
    fig, ax = _new_axes(ax, (4.8, 1.1 + 0.42 * len(agents)))
    _interval_rows(
        ax, agents, rows[metric].to_numpy(dtype=float),
        rows[f"{metric}_ci_low"].to_numpy(dtype=float),
        rows[f"{metric}_ci_high"].to_numpy(dtype=float), [colors[a] for a in agents],
    )  # fmt: skip
    short = AGGREGATE_LABELS.get(metric, metric)
    ax.set_xlabel(f"{short} of normalised score (1 = DP optimum)")
    ax.margins(x=0.08)
    ax.set_title(title or f"{short} ({tasks} tasks), 95% CI")
    return fig


def plot_improvement(
    table: pd.DataFrame, ax: Axes | None = None, tasks: str | None = "all", title: str | None = None
) -> Figure:
    """P(reference > X) with 95% CIs (``beyond.improvement_table`` rows of ``tasks``), one
    row per other agent X, a dashed line at 0.5."""
    rows = table[table["tasks"] == tasks] if tasks is not None else table
    references = list(dict.fromkeys(rows["reference"]))
    if len(references) != 1:
        raise ValueError(f"plot_improvement draws one reference, got {references}")
    reference = references[0]
    agents = list(rows["other"])
    kinds = dict(zip(rows["other"], rows.get("other_kind", [None] * len(rows)), strict=True))
    labels = [reference, *agents]
    ref_kind = rows["reference_kind"].iloc[0] if "reference_kind" in rows else None
    colors = series_colors(labels, [ref_kind, *(kinds.get(a) for a in agents)])
    fig, ax = _new_axes(ax, (4.8, 1.1 + 0.42 * len(agents)))
    ax.axvline(0.5, color="0.35", linestyle="--", linewidth=1.0, zorder=1)
    _interval_rows(
        ax, agents, rows["probability"].to_numpy(dtype=float),
        rows["probability_ci_low"].to_numpy(dtype=float),
        rows["probability_ci_high"].to_numpy(dtype=float), [colors[a] for a in agents],
    )  # fmt: skip
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel(f"P({reference} > X)")
    ax.set_ylabel("X")
    ax.set_title(title or f"Probability of improvement ({tasks} tasks), 95% CI")
    return fig
