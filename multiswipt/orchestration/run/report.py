"""Plots and tables of a run folder: learning curves, per-cluster bars against the baselines, the
fleet's trajectories from above, one cluster's trajectory and batteries, scaling figures, cross
heatmaps, rendered frames. Matplotlib with the Agg backend only (no display needed)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.orchestration.run.folder import atomic_write_bytes


def _figure(figsize=(7, 4)):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, dpi=110)


def _save(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _colour(k: int):
    import matplotlib

    return matplotlib.colormaps["tab10"](int(k) % 10)


def _smooth(y: np.ndarray, width: int) -> np.ndarray:
    if width <= 1 or len(y) < width:
        return y
    kernel = np.ones(width) / width
    head = np.array([y[: i + 1].mean() for i in range(width - 1)])
    return np.concatenate([head, np.convolve(y, kernel, mode="valid")])


def _episode_lines(
    ax, rows: list[dict[str, Any]], key: str, width: int, colour, label: str
) -> None:
    rows = sorted(rows, key=lambda r: int(r["episode"]))
    x = np.array([int(r["step"]) for r in rows])
    y = np.array([float(r[key]) for r in rows])
    ax.plot(x, _smooth(y, width), color=colour, lw=1.0, label=label)


def _eval_marks(ax, evals: list[dict[str, Any]], key: str, colour, label: str | None) -> None:
    if evals:
        ax.plot(
            [int(r["step"]) for r in evals],
            [float(r[key]) for r in evals],
            ls="none",
            marker="D",
            ms=4,
            color=colour,
            mec="k",
            mew=0.4,
            zorder=5,
            label=label,
        )


def learning_curves(
    curves: list[dict[str, Any]],
    path: Path,
    evals: list[dict[str, Any]] | None = None,
    references: dict[str, float] | None = None,
) -> None:
    """The paper's diagnostic curves per training episode: the fleet's return (sum over clusters)
    and each cluster's return, out-of-bound penalty, charging reward and mean battery, with the
    periodic deterministic evaluations (``evals.csv``) as diamonds; ``references`` (a rule's
    name: its fleet return on the held-out seeds) are dashed lines on the fleet's panel."""
    fleet = [r for r in curves if str(r["cluster"]) == "fleet"]
    per = [r for r in curves if str(r["cluster"]) != "fleet"]
    if not per:
        return
    evals = evals or []
    clusters = sorted({int(r["cluster"]) for r in per})
    n_ep = max(int(r["episode"]) for r in per)
    width = max(1, n_ep // 20)
    fig = _figure((12, 9.5))
    axes = fig.subplots(3, 2).ravel()
    steps_label = "training env steps per UAV"
    # The fleet: its return summed over clusters; evaluations summed over clusters likewise.
    ax = axes[0]
    if fleet:
        _episode_lines(ax, fleet, "return", width, "k", "fleet (training episodes)")
    by_step: dict[int, list[float]] = {}
    for r in evals:
        by_step.setdefault(int(r["step"]), []).append(float(r["return"]))
    full = [
        {"step": s, "return": sum(v)} for s, v in sorted(by_step.items()) if len(v) == len(clusters)
    ]
    _eval_marks(ax, full, "return", "0.5", "fleet (deterministic evaluation)")
    for i, (name, value) in enumerate((references or {}).items()):
        ax.axhline(value, ls="--", lw=1.0, color=_colour(i + 1), label=f"{name}, held-out seeds")
    ax.set_title("fleet return per episode (sum over clusters)", fontsize=9)
    ax.set_ylabel("return (reward units)", fontsize=8)
    ax.legend(fontsize=6)
    panels = [
        ("return", "return per episode, each cluster", "return (reward units)"),
        ("reward_out_of_bound", "out-of-bound penalty per episode", "penalty (reward units)"),
        ("reward_charging", "charging reward per episode", "reward (reward units)"),
        ("mean_energy_uj", "mean terminal battery per episode", "battery (uJ)"),
        ("final_energy_uj", "terminal battery at the episode's end", "battery (uJ)"),
    ]
    for ax, (key, title, ylabel) in zip(axes[1:], panels):
        for c in clusters:
            _episode_lines(
                ax,
                [r for r in per if int(r["cluster"]) == c],
                key,
                width,
                _colour(c),
                f"cluster {c}",
            )
            if key in ("return", "mean_energy_uj"):
                _eval_marks(ax, [r for r in evals if int(r["cluster"]) == c], key, _colour(c), None)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel, fontsize=8)
    for ax in axes:
        ax.set_xlabel(steps_label, fontsize=8)
        ax.tick_params(labelsize=7)
    if len(clusters) <= 10:
        handles, labels = axes[1].get_legend_handles_labels()
        if evals:
            from matplotlib.lines import Line2D

            handles.append(
                Line2D([], [], ls="none", marker="D", ms=4, color="0.6", mec="k", mew=0.4)
            )
            labels.append("evaluation (deterministic)")
        axes[1].legend(handles, labels, fontsize=6, ncol=2)
    fig.suptitle(
        f"learning curves (lines: moving mean over {width} training episodes)", fontsize=10
    )
    fig.tight_layout()
    _save(fig, path)


def _spread(res: dict[str, Any], cluster: int, key: str) -> tuple[float, float, float]:
    """Mean and (min, max) over the evaluation episodes of one cluster's figure."""
    c = next(c for c in res["clusters"] if c["cluster"] == cluster)
    per = c.get(f"episode_{key}") or [c[key]]
    return float(c[key]), float(np.min(per)), float(np.max(per))


def cluster_bars(
    policy: dict[str, Any], baselines: dict[str, dict[str, Any]], label: str, path: Path
) -> None:
    """Per-cluster return and mean battery of the policy beside each baseline: bars are means over
    the evaluation seeds, whiskers their range (min to max), a dot marks each bar's value so a
    bar near zero stays visible."""
    names = [label, *baselines]
    results = [policy, *baselines.values()]
    clusters = [r["cluster"] for r in policy["clusters"]]
    sizes = {c["cluster"]: c["n_terminals"] for c in policy["clusters"]}
    n_seeds = len(policy["clusters"][0].get("episode_return") or [0])
    fig = _figure((max(7, 1.3 * len(clusters) + 3), 6.5))
    axes = fig.subplots(2, 1)
    width = 0.8 / len(names)
    x = np.arange(len(clusters))
    for ax, key, title, ylabel in (
        (axes[0], "return", "return per cluster", "return per episode (reward units)"),
        (axes[1], "mean_energy_uj", "mean terminal battery per cluster", "mean battery (uJ)"),
    ):
        for j, (name, res) in enumerate(zip(names, results)):
            spread = np.array([_spread(res, k, key) for k in clusters])
            xs = x + (j - (len(names) - 1) / 2) * width
            colour = _colour(j)
            ax.bar(xs, spread[:, 0], width, color=colour, label=name)
            ax.errorbar(
                xs,
                spread[:, 0],
                yerr=[spread[:, 0] - spread[:, 1], spread[:, 2] - spread[:, 0]],
                fmt="none",
                ecolor="k",
                elinewidth=0.7,
                capsize=2,
            )
            ax.plot(
                xs,
                spread[:, 0],
                ls="none",
                marker="o",
                ms=4,
                color=colour,
                mec="k",
                mew=0.5,
                zorder=4,
            )
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(x, [f"c{k} ({sizes[k]} terminals)" for k in clusters], fontsize=7)
        ax.set_xlabel("cluster", fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        fontsize=7,
        ncol=len(names),
        loc="upper center",
        bbox_to_anchor=(0.5, 0.97),
        frameon=False,
    )
    fig.suptitle(
        f"evaluation on {n_seeds} fixed seeds: bars (and dots) are means, whiskers the "
        "range over the seeds",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    _save(fig, path)


def _top_view_legend(ax) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    grey = "0.45"
    handles = [
        Line2D([], [], ls="none", marker="o", ms=5, color=grey, mec="k", mew=0.3, label="terminal"),
        Patch(fill=False, ec=grey, ls="--", label="UAV flight region"),
        Line2D([], [], color=grey, lw=1.2, label="UAV trajectory"),
        Line2D([], [], ls="none", marker="o", ms=6, color=grey, mec="k", label="start"),
        Line2D([], [], ls="none", marker="^", ms=7, color=grey, mec="k", label="end"),
    ]
    ax.legend(
        handles=handles,
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        title="colour: cluster",
        title_fontsize=7,
    )


def fleet_top_view(
    network,
    trails: np.ndarray | None,
    cluster_ids: list[int],
    path: Path,
    title: str = "fleet trajectories (first evaluation episode)",
) -> None:
    """Terminals by cluster, flight regions and each UAV's trajectory, seen from above."""
    from matplotlib.patches import Rectangle

    part = network.partition
    pos = network.layout.positions_m
    area = network.layout.area_m
    fig = _figure((8.5, 7))
    ax = fig.add_subplot(1, 1, 1)
    for k in range(part.n_clusters):
        m = part.labels == k
        ax.scatter(
            pos[m, 0], pos[m, 1], s=18, color=_colour(k), edgecolors="k", linewidths=0.3, zorder=3
        )
        x0, y0, x1, y1 = part.regions_m[k]
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=_colour(k), lw=0.6, ls="--")
        )
        # The cluster id at its region's top-left corner, inside the box.
        ax.text(
            x0,
            y1,
            f" c{k}",
            color=_colour(k),
            fontsize=8,
            fontweight="bold",
            va="top",
            ha="left",
            zorder=6,
        )
    if trails is not None:
        for n, k in enumerate(cluster_ids):
            ax.plot(trails[:, n, 0], trails[:, n, 1], color=_colour(k), lw=1.2, zorder=4)
            ax.plot(*trails[0, n], marker="o", color=_colour(k), mec="k", ms=5, zorder=5)
            ax.plot(*trails[-1, n], marker="^", color=_colour(k), mec="k", ms=7, zorder=5)
    ax.set_xlim(area[0], area[2])
    ax.set_ylim(area[1], area[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    _top_view_legend(ax)
    _save(fig, path)


def cluster_trajectory(
    network,
    trails: np.ndarray | None,
    batteries_j: np.ndarray | None,
    cluster_ids: list[int],
    cluster: int,
    battery_min_j: float,
    slot_s: float,
    path: Path,
) -> None:
    """One cluster's first evaluation episode: the UAV's path from above coloured by time, its
    terminals numbered, and beside it each terminal's battery over the episode."""
    if trails is None or cluster not in cluster_ids:
        return
    from matplotlib.patches import Rectangle

    n = cluster_ids.index(cluster)
    part = network.partition
    pos = network.layout.positions_m[part.labels == cluster]  # the world's order of the cluster
    tr = trails[:, n]
    t_s = np.arange(len(tr)) * slot_s
    fig = _figure((12, 5.2))
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.1]})
    x0, y0, x1, y1 = part.regions_m[cluster]
    ax.add_patch(
        Rectangle(
            (x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.4", lw=0.8, ls="--", label="flight region"
        )
    )
    ax.plot(tr[:, 0], tr[:, 1], color="0.75", lw=0.8, zorder=2)
    pts = ax.scatter(
        tr[:, 0], tr[:, 1], c=t_s, cmap="viridis", s=22, zorder=3, label="UAV, each slot"
    )
    ax.plot(*tr[0], marker="o", ls="none", mfc="none", mec="k", ms=10, zorder=4, label="start")
    ax.plot(*tr[-1], marker="^", ls="none", mfc="none", mec="k", ms=11, zorder=4, label="end")
    ax.scatter(
        pos[:, 0],
        pos[:, 1],
        marker="s",
        s=34,
        c=[_colour(i) for i in range(len(pos))],
        edgecolors="k",
        linewidths=0.4,
        zorder=3,
        label="terminal (colour of its battery)",
    )
    for i, (x, y) in enumerate(pos):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    fig.colorbar(pts, ax=ax, shrink=0.85, label="time (s)")
    ax.set_aspect("equal")
    pad = 0.05 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"cluster {cluster}: UAV path from above over its {len(pos)} terminals", fontsize=9
    )
    ax.legend(fontsize=7, loc="best")
    if batteries_j is not None:
        b_uj = batteries_j[:, n, : len(pos)] * 1e6
        for i in range(len(pos)):
            bx.plot(t_s, b_uj[:, i], lw=1.0, color=_colour(i), label=f"terminal {i}")
        bx.axhline(battery_min_j * 1e6, color="r", lw=0.8, ls=":", label="E_min")
        bx.set_xlabel("time (s)")
        bx.set_ylabel("battery (uJ)")
        bx.set_title("terminal batteries over the episode", fontsize=9)
        bx.legend(fontsize=6, ncol=2 if len(pos) > 8 else 1, loc="best")
    else:
        bx.set_axis_off()
    fig.tight_layout()
    _save(fig, path)


def heatmap(
    matrix: np.ndarray, labels: list[str], title: str, path: Path, value_label: str = ""
) -> None:
    """A labelled heatmap (rows: policy of cluster j; columns: evaluated on cluster k)."""
    fig = _figure((1.0 + 0.6 * len(labels), 0.8 + 0.55 * len(labels)))
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(matrix, cmap="viridis")
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("evaluated on cluster")
    ax.set_ylabel("policy of cluster")
    if len(labels) <= 12:
        for i in range(matrix.shape[0]):
            for j in range(matrix.shape[1]):
                light = im.norm(matrix[i, j]) > 0.6  # viridis is light at its top: dark text there
                ax.text(
                    j,
                    i,
                    f"{matrix[i, j]:.0f}",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="k" if light else "w",
                )
    fig.colorbar(im, ax=ax, shrink=0.8, label=value_label)
    ax.set_title(title, fontsize=9)
    _save(fig, path)


def t_half_width(values: np.ndarray) -> Any:
    """Half the width of the 95 % t-interval of the mean over the first axis of ``values`` (at
    least two rows; one figure per column of a 2-D array)."""
    from scipy import stats

    n = values.shape[0]
    return stats.t.ppf(0.975, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)


def mean_interval(values: np.ndarray, bounds: tuple[float, float]) -> tuple[float, float, float]:
    """The mean of ``values`` and its 95 % t-interval (from as many values as there are), clipped
    to ``bounds``; NaNs for no values, a zero-width interval for one."""
    if values.size == 0:
        return np.nan, np.nan, np.nan
    m = float(values.mean())
    half = float(t_half_width(values)) if values.size >= 2 else 0.0
    return m, max(m - half, bounds[0]), min(m + half, bounds[1])


def scaling_plots(
    rows: list[dict[str, Any]],
    figures: list[tuple[str, str, tuple[float, float]]],
    out_dir: Path,
    references: dict[str, tuple[str, ...]] | None = None,
) -> list[Path]:
    """Each figure against the UAV count: the mean over the seeds actually run with a 95 %
    t-interval, clipped to the figure's range (a Jain index stays in [0, 1], a time above 0);
    ``references[figure]`` names rules whose ``<rule>_<figure>`` columns are drawn beside it."""
    made = []
    references = references or {}
    counts = sorted({int(r["n_uavs"]) for r in rows})
    n_seeds = len({r["seed"] for r in rows})
    for key, label, (lo_bound, hi_bound) in figures:
        means, lows, highs = [], [], []
        for n in counts:
            vals = np.array(
                [
                    float(r[key])
                    for r in rows
                    if int(r["n_uavs"]) == n and r.get(key) not in (None, "")
                ]
            )
            m, lo, hi = mean_interval(vals, (lo_bound, hi_bound))
            means.append(m)
            lows.append(lo)
            highs.append(hi)
        fig = _figure((6, 4))
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(counts, means, marker="o", label=f"mean over {n_seeds} seed(s)")
        if n_seeds >= 2:
            clip = (
                f", clipped to [{lo_bound:g}, {hi_bound:g}]"
                if np.isfinite(hi_bound)
                else f", clipped at {lo_bound:g}"
                if np.isfinite(lo_bound)
                else ""
            )
            ax.fill_between(counts, lows, highs, alpha=0.25, label=f"95 % t-interval{clip}")
        for i, rule in enumerate(references.get(key, ())):
            ref = [first_value(rows, n, f"{rule}_{key}") for n in counts]
            if all(v is not None for v in ref):
                ax.plot(counts, ref, linestyle="--", color=_colour(i + 1), label=rule)
        ax.set_xscale("log", base=2)
        ax.set_xticks(counts, [str(c) for c in counts])
        ax.set_xlabel("UAVs (= clusters)")
        ax.set_ylabel(label)
        ax.set_title(f"{label} vs UAV count", fontsize=9)
        ax.legend(fontsize=7)
        path = out_dir / f"scaling_{key}.png"
        _save(fig, path)
        made.append(path)
    return made


def first_value(rows: list[dict[str, Any]], n_uavs: int, key: str) -> float | None:
    """The first row's ``key`` at ``n_uavs`` UAVs (a rule's figure, the same for every seed)."""
    for r in rows:
        if int(r["n_uavs"]) == n_uavs and r.get(key) not in (None, ""):
            return float(r[key])
    return None


def write_gif(frames: list[np.ndarray], path: Path, fps: int = 4) -> None:
    """An animated GIF of RGB frames."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(
        buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
    )
    atomic_write_bytes(path, buf.getvalue())


def write_png(frame: np.ndarray, path: Path) -> None:
    """One RGB frame as PNG."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
