"""Plots and tables of a run folder: learning curves, per-cluster bars against the baselines, the
fleet's trajectories from above, one cluster's 3-D trajectory, scaling figures, cross heatmaps,
rendered frames. Matplotlib with the Agg backend only (no display needed)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.orchestration.run_dir import atomic_write_bytes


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


def learning_curves(curves: list[dict[str, Any]], path: Path) -> None:
    """Return, out-of-bound penalty, charging reward and mean battery per episode (the paper's
    diagnostic curves), per cluster, with the fleet's sum of returns."""
    if not curves:
        return
    clusters = sorted({int(r["cluster"]) for r in curves})
    panels = [("return", "return per episode"), ("reward_out_of_bound", "out-of-bound penalty"),
              ("reward_charging", "charging reward"), ("mean_energy_uj", "mean battery (uJ)")]
    fig = _figure((11, 7))
    axes = fig.subplots(2, 2)
    n_ep = max(int(r["episode"]) for r in curves)
    width = max(1, n_ep // 20)
    for ax, (key, title) in zip(axes.ravel(), panels):
        for c in clusters:
            rows = sorted((r for r in curves if int(r["cluster"]) == c), key=lambda r: int(r["episode"]))
            x = np.array([int(r["step"]) for r in rows])
            y = np.array([float(r[key]) for r in rows])
            ax.plot(x, _smooth(y, width), color=_colour(c), lw=1.0, label=f"cluster {c}")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("env steps", fontsize=8)
        ax.tick_params(labelsize=7)
    if len(clusters) <= 10:
        axes[0, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(f"learning curves (moving mean over {width} episodes)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def cluster_bars(policy: dict[str, Any], baselines: dict[str, dict[str, Any]], label: str,
                 path: Path) -> None:
    """Per-cluster return and mean battery of the policy beside each baseline."""
    names = [label, *baselines]
    results = [policy, *baselines.values()]
    clusters = [r["cluster"] for r in policy["clusters"]]
    fig = _figure((max(7, 1.2 * len(clusters) + 3), 6))
    axes = fig.subplots(2, 1)
    width = 0.8 / len(names)
    x = np.arange(len(clusters))
    for ax, key, title in ((axes[0], "return", "return per cluster"),
                           (axes[1], "mean_energy_uj", "mean battery per cluster (uJ)")):
        for j, (name, res) in enumerate(zip(names, results)):
            vals = [next(c[key] for c in res["clusters"] if c["cluster"] == k) for k in clusters]
            ax.bar(x + (j - (len(names) - 1) / 2) * width, vals, width, label=name)
        ax.set_xticks(x, [f"c{k}" for k in clusters], fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, ncol=len(names))
    fig.tight_layout()
    _save(fig, path)


def fleet_top_view(network, trails: np.ndarray | None, cluster_ids: list[int], path: Path,
                   title: str = "fleet trajectories (first evaluation episode)") -> None:
    """Terminals by cluster, flight regions and each UAV's trajectory, seen from above."""
    from matplotlib.patches import Rectangle

    part = network.partition
    pos = network.layout.positions_m
    area = network.layout.area_m
    fig = _figure((7, 7))
    ax = fig.add_subplot(1, 1, 1)
    for k in range(part.n_clusters):
        m = part.labels == k
        ax.scatter(pos[m, 0], pos[m, 1], s=18, color=_colour(k), edgecolors="k", linewidths=0.3, zorder=3)
        x0, y0, x1, y1 = part.regions_m[k]
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=_colour(k), lw=0.6, ls="--"))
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
    _save(fig, path)


def trajectory_3d(network, trails: np.ndarray | None, cluster_ids: list[int], cluster: int,
                  altitude_m: float, path: Path) -> None:
    """One cluster's 3-D trajectory at altitude H over its terminals (the paper's figure)."""
    if trails is None or cluster not in cluster_ids:
        return
    n = cluster_ids.index(cluster)
    part = network.partition
    pos = network.layout.positions_m[part.labels == cluster]
    fig = _figure((6.5, 5.5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    tr = trails[:, n]
    ax.plot(tr[:, 0], tr[:, 1], np.full(len(tr), altitude_m), color=_colour(cluster), lw=1.5, label="UAV")
    ax.scatter(tr[0, 0], tr[0, 1], altitude_m, marker="o", color="g", s=30, label="start")
    ax.scatter(tr[-1, 0], tr[-1, 1], altitude_m, marker="^", color="r", s=40, label="end")
    ax.scatter(pos[:, 0], pos[:, 1], np.zeros(len(pos)), color="k", s=25, label="terminals")
    for x, y in pos:
        ax.plot([x, x], [y, y], [0, altitude_m], color="0.8", lw=0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_zlim(0, altitude_m * 1.3)
    ax.set_title(f"cluster {cluster}: UAV trajectory over its {len(pos)} terminals", fontsize=9)
    ax.legend(fontsize=7)
    _save(fig, path)


def heatmap(matrix: np.ndarray, labels: list[str], title: str, path: Path) -> None:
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
                ax.text(j, i, f"{matrix[i, j]:.0f}", ha="center", va="center", fontsize=6, color="w")
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title(title, fontsize=9)
    _save(fig, path)


def scaling_plots(rows: list[dict[str, Any]], figures: list[tuple[str, str]], out_dir: Path) -> list[Path]:
    """Each figure against the UAV count, mean with a 95 % t-interval over the seeds actually run."""
    from scipy import stats

    made = []
    counts = sorted({int(r["n_uavs"]) for r in rows})
    for key, label in figures:
        means, lows, highs = [], [], []
        for n in counts:
            vals = np.array([float(r[key]) for r in rows if int(r["n_uavs"]) == n and r.get(key) not in
                             (None, "")])
            if vals.size == 0:
                means.append(np.nan)
                lows.append(np.nan)
                highs.append(np.nan)
                continue
            m = float(vals.mean())
            if vals.size >= 2:
                half = float(stats.t.ppf(0.975, vals.size - 1) * vals.std(ddof=1) / np.sqrt(vals.size))
            else:
                half = 0.0
            means.append(m)
            lows.append(m - half)
            highs.append(m + half)
        fig = _figure((6, 4))
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(counts, means, marker="o")
        ax.fill_between(counts, lows, highs, alpha=0.25)
        ax.set_xscale("log", base=2)
        ax.set_xticks(counts, [str(c) for c in counts])
        ax.set_xlabel("UAVs")
        ax.set_ylabel(label)
        n_seeds = len({r["seed"] for r in rows})
        ax.set_title(f"{label} vs UAV count (95 % t-interval over {n_seeds} seed(s))", fontsize=9)
        path = out_dir / f"scaling_{key}.png"
        _save(fig, path)
        made.append(path)
    return made


def write_gif(frames: list[np.ndarray], path: Path, fps: int = 4) -> None:
    """An animated GIF of RGB frames."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    atomic_write_bytes(path, buf.getvalue())


def write_png(frame: np.ndarray, path: Path) -> None:
    """One RGB frame as PNG."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
