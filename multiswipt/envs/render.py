"""Top view of a fleet as an RGB array: area, terminals by cluster and battery, beams, UAV
trails."""

from __future__ import annotations

import numpy as np


def top_view_rgb(core, size_px: int = 512) -> np.ndarray:
    """Render the current state of a ``FleetCore`` as an (H, W, 3) uint8 image."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    w = core.world
    area = core.network.layout.area_m
    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.12, 0.1, 0.62, 0.82))
    ax.set_xlim(area[0], area[2])
    ax.set_ylim(area[1], area[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(
        f"slot {w.slot}/{w.physics.horizon_slots} ({w.slot * w.physics.slot_s:g} s)", fontsize=9
    )
    cmap = matplotlib.colormaps["tab10"]
    for n in range(w.n_uavs):
        colour = cmap(int(core.cluster_ids[n]) % 10)
        x0, y0, x1, y1 = w.regions_m[n]
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=colour, lw=0.6, ls="--"))
        members = w.mask[n]
        level = np.clip(w.battery_j[n][members] / w.physics.battery_max_j, 0.0, 1.0)
        ax.scatter(
            w.terminal_xy_m[n][members, 0],
            w.terminal_xy_m[n][members, 1],
            s=30,
            c=[colour],
            alpha=0.25 + 0.75 * level,
            edgecolors="k",
            linewidths=0.4,
            zorder=3,
        )
        ax.add_patch(
            Circle(tuple(w.position_m[n]), w.beam_radius_m, color=colour, alpha=0.2, zorder=2)
        )
        if core.trails:
            trail = np.array([t[n] for t in core.trails])
            ax.plot(trail[:, 0], trail[:, 1], color=colour, lw=1.0, zorder=4)
        ax.plot(*w.position_m[n], marker="^", color=colour, mec="k", ms=7, zorder=5)
    _legend(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return rgba[..., :3].copy()


def _legend(fig) -> None:
    """What each mark means (colours are clusters), right of the map."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    grey = "0.45"
    handles = [
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            ms=6,
            color=grey,
            mec="k",
            mew=0.4,
            label="terminal\n(darker: fuller)",
        ),
        Line2D([], [], ls="none", marker="^", ms=7, color=grey, mec="k", label="UAV"),
        Patch(color=grey, alpha=0.25, label="beam footprint"),
        Line2D([], [], color=grey, lw=1.0, label="UAV trail"),
        Patch(fill=False, ec=grey, ls="--", label="flight region"),
    ]
    fig.legend(
        handles=handles,
        loc="center left",
        bbox_to_anchor=(0.73, 0.5),
        fontsize=6.5,
        title="colour: cluster",
        title_fontsize=7,
        frameon=False,
    )
