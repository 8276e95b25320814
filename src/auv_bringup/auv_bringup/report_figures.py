"""The report's figures, one PNG per figure of the paper (Yao et al. 2020, Figs. 3-6), every bag overlaid.

NED throughout: horizontal views put η (east) on x and ξ (north) on y; depth ζ increases downwards.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from auv_bringup.report import MissionData  # noqa: E402

ZOOM_HALF_WIDTH = 20.0  # m, around an obstacle's centre in the close-ups
OBSTACLE_COLOUR = "tab:red"
DPI = 110


def _colour(index: int) -> str:
    return f"C{index % 10}"


def _mission(data: MissionData) -> np.ndarray:
    return data.t <= data.end_time + 1e-9


def _obstacles(missions: Sequence[MissionData]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The obstacles of the first bag that has any (the scenario is the same for every method)."""
    return next((m.obstacles for m in missions if m.obstacles), [])


def _waypoints(missions: Sequence[MissionData]) -> np.ndarray:
    return next((m.waypoints for m in missions if len(m.waypoints)), np.zeros((0, 3)))


def _draw_circles(ax, obstacles, horizontal: bool) -> None:
    for shape, centre, size in obstacles:
        radius = 0.5 * size[0]
        xy = (centre[1], centre[0]) if horizontal else (centre[0], centre[2])
        ax.add_patch(Circle(xy, radius, color=OBSTACLE_COLOUR, alpha=0.35, lw=1))


def figure_path(missions: Sequence[MissionData], path: Path) -> None:
    """Fig. 3: 3-D path, horizontal projection, close-ups of the obstacles, vertical projection."""
    fig = plt.figure(figsize=(15, 10))
    grid = fig.add_gridspec(2, 3, width_ratios=(1.3, 1.0, 1.0))
    ax3d = fig.add_subplot(grid[0, 0], projection="3d")
    ax_v = fig.add_subplot(grid[1, 0])
    ax_h = fig.add_subplot(grid[:, 1])  # the path runs north-south: a tall panel keeps it at equal scale
    zooms = [fig.add_subplot(grid[0, 2]), fig.add_subplot(grid[1, 2])]
    obstacles = _obstacles(missions)
    waypoints = _waypoints(missions)
    for index, m in enumerate(missions):
        p = m.position[_mission(m)]
        kw = dict(color=_colour(index), lw=1.2, label=m.name)
        ax3d.plot(p[:, 1], p[:, 0], p[:, 2], **kw)
        ax_h.plot(p[:, 1], p[:, 0], **kw)
        ax_v.plot(p[:, 0], p[:, 2], **kw)
        for ax in zooms:
            ax.plot(p[:, 1], p[:, 0], **kw)
    if len(waypoints):
        w = waypoints
        ax3d.plot(w[:, 1], w[:, 0], w[:, 2], "k--o", ms=3, lw=0.7, label="waypoints")
        ax_h.plot(w[:, 1], w[:, 0], "k--o", ms=4, lw=0.7, label="waypoints")
        ax_v.plot(w[:, 0], w[:, 2], "k--o", ms=4, lw=0.7, label="waypoints")
        for ax in zooms:
            ax.plot(w[:, 1], w[:, 0], "k--o", ms=4, lw=0.7, label="waypoints")
    u, v = np.mgrid[0:2 * math.pi:24j, 0:math.pi:12j]
    for shape, centre, size in obstacles:
        r = 0.5 * size[0]
        ax3d.plot_surface(centre[1] + r * np.cos(u) * np.sin(v), centre[0] + r * np.sin(u) * np.sin(v),
                          centre[2] + r * np.cos(v), color=OBSTACLE_COLOUR, alpha=0.4, linewidth=0)
    _draw_circles(ax_h, obstacles, horizontal=True)
    _draw_circles(ax_v, obstacles, horizontal=False)
    ax3d.set(xlabel="η east (m)", ylabel="ξ north (m)", zlabel="ζ depth (m)", title="3-D path")
    ax3d.invert_zaxis()
    ax_h.set(xlabel="η east (m)", ylabel="ξ north (m)", title="horizontal projection")
    ax_h.set_aspect("equal", adjustable="box")
    ax_v.set(xlabel="ξ north (m)", ylabel="ζ depth (m)", title="vertical projection")
    ax_v.invert_yaxis()
    for number, ax in enumerate(zooms):
        if number < len(obstacles):
            _, centre, _ = obstacles[number]
            _draw_circles(ax, [obstacles[number]], horizontal=True)
            ax.set_xlim(centre[1] - ZOOM_HALF_WIDTH, centre[1] + ZOOM_HALF_WIDTH)
            ax.set_ylim(centre[0] - ZOOM_HALF_WIDTH, centre[0] + ZOOM_HALF_WIDTH)
            ax.set_aspect("equal")
            ax.set(xlabel="η east (m)", ylabel="ξ north (m)", title=f"obstacle {number + 1}")
        else:
            ax.text(0.5, 0.5, f"no obstacle {number + 1}", ha="center", va="center", transform=ax.transAxes)
            ax.set(title=f"obstacle {number + 1}")
    for ax in (ax_h, ax_v, *zooms):
        ax.grid(True, alpha=0.3)
    ax_h.legend(loc="lower center", bbox_to_anchor=(0.5, 1.04), fontsize=8)
    fig.tight_layout(h_pad=2.5)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _time_panels(rows: int, title: str):
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.4 * rows), sharex=True)
    fig.suptitle(title)
    return fig, np.atleast_1d(axes)


def _finish(fig, axes, path: Path) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def figure_errors(missions: Sequence[MissionData], path: Path) -> None:
    """Fig. 4: y_e with the penalty y_ed, z_e, θ_e and ψ_e against time."""
    fig, axes = _time_panels(4, "path-following errors")
    for index, m in enumerate(missions):
        keep = _mission(m)
        t, e, colour = m.t[keep], m.path_error[keep], _colour(index)
        axes[0].plot(t, e[:, 1], color=colour, lw=1, label=f"{m.name} y_e")
        axes[0].plot(t, m.cross_offset[keep], color=colour, lw=1, ls="--", label=f"{m.name} y_ed")
        axes[1].plot(t, e[:, 2], color=colour, lw=1, label=m.name)
        axes[2].plot(t, np.degrees(e[:, 3]), color=colour, lw=1, label=m.name)
        axes[3].plot(t, np.degrees(e[:, 4]), color=colour, lw=1, label=m.name)
    for ax, label in zip(axes, ("y_e, y_ed (m)", "z_e (m)", "θ_e (deg)", "ψ_e (deg)")):
        ax.set_ylabel(label)
    _finish(fig, axes, path)


def figure_actuators(missions: Sequence[MissionData], path: Path, fin_limit: float) -> None:
    """Fig. 5: propeller speed, stern-plane and rudder angles, with the fin limits."""
    fig, axes = _time_panels(3, "actuators (applied)")
    for index, m in enumerate(missions):
        keep = _mission(m)
        t, a, colour = m.t[keep], m.actuators[keep], _colour(index)
        axes[0].plot(t, a[:, 0], color=colour, lw=1, label=m.name)
        axes[1].plot(t, np.degrees(a[:, 1]), color=colour, lw=1, label=m.name)
        axes[2].plot(t, np.degrees(a[:, 2]), color=colour, lw=1, label=m.name)
    limit = math.degrees(fin_limit)
    for ax in axes[1:]:
        for sign in (1, -1):
            ax.axhline(sign * limit, color="k", ls="--", lw=0.8, label=f"±{limit:.0f}° limit" if sign > 0 else None)
    for ax, label in zip(axes, ("n_p (rad/s)", "δ_s (deg)", "δ_r (deg)")):
        ax.set_ylabel(label)
    _finish(fig, axes, path)


def figure_velocities(missions: Sequence[MissionData], path: Path, rate_bounds: tuple[float, float]) -> None:
    """Fig. 6: u, v, w; q and r against q_d and r_d and the MPC bounds; the stability-constraint value."""
    fig, axes = _time_panels(6, "velocities, rate setpoints and the stability constraint")
    for index, m in enumerate(missions):
        keep = _mission(m)
        t, nu, sp, colour = m.t[keep], m.velocity[keep], m.setpoint[keep], _colour(index)
        axes[0].plot(t, nu[:, 0], color=colour, lw=1, label=f"{m.name} u")
        axes[0].plot(t, sp[:, 0], color=colour, lw=0.8, ls=":", label=f"{m.name} u_d")
        axes[1].plot(t, nu[:, 1], color=colour, lw=1, label=m.name)
        axes[2].plot(t, nu[:, 2], color=colour, lw=1, label=m.name)
        axes[3].plot(t, nu[:, 3], color=colour, lw=1, label=f"{m.name} q")
        axes[3].plot(t, sp[:, 1], color=colour, lw=0.8, ls="--", label=f"{m.name} q_d")
        axes[4].plot(t, nu[:, 4], color=colour, lw=1, label=f"{m.name} r")
        axes[4].plot(t, sp[:, 2], color=colour, lw=0.8, ls="--", label=f"{m.name} r_d")
        if m.stability_time.size:
            s_keep = m.stability_time <= m.end_time + 1e-9
            axes[5].plot(m.stability_time[s_keep], m.stability_value[s_keep], color=colour, lw=1, label=m.name)
    for ax, bound, name in ((axes[3], rate_bounds[0], "q"), (axes[4], rate_bounds[1], "r")):
        for sign in (1, -1):
            ax.axhline(sign * bound, color="k", ls="--", lw=0.8,
                       label=f"MPC bound ±{bound:g} rad/s" if sign > 0 else None)
    for ax, label in zip(axes, ("u (m/s)", "v (m/s)", "w (m/s)", "q (rad/s)", "r (rad/s)", "stability value")):
        ax.set_ylabel(label)
    _finish(fig, axes, path)


def write_figures(missions: Sequence[MissionData], out: Path, fin_limit: float,
                  rate_bounds: tuple[float, float]) -> list[str]:
    """fig3.png ... fig6.png under ``out``; returns their names."""
    figure_path(missions, out / "fig3.png")
    figure_errors(missions, out / "fig4.png")
    figure_actuators(missions, out / "fig5.png", fin_limit)
    figure_velocities(missions, out / "fig6.png", rate_bounds)
    return ["fig3", "fig4", "fig5", "fig6"]
