"""The report's figures, one per figure of the paper (Yao et al. 2020, Figs. 3-6), every bag overlaid.

NED throughout: horizontal views put η (east) on x and ξ (north) on y; depth ζ increases downwards. The limit
lines are the runs' own: the fin limit each run's controller used, the MPC's bounds each run's guidance had.

The only report module that plots: pyplot is imported when a figure is made, not at import, so that the caller
(the auv-report command) chooses the backend first.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.patches import Circle, FancyBboxPatch, Rectangle

from auv_bringup.report_data import MissionData, distinct_fin_limits, distinct_obstacles, in_mission, same_obstacle
from auv_bringup.report_settings import fin_limit_text

ZOOM_HALF_WIDTH = 20.0  # m, around an obstacle's centre in the close-ups (at least; more for a large obstacle)
ZOOM_MARGIN = 5.0       # m, beyond an obstacle's safe-distance ring in its close-up
OBSTACLE_COLOUR = "tab:red"
CONTACT_COLOUR = "k"
DPI = 110


def _colour(index: int) -> str:
    return f"C{index % 10}"


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _safe_distances(missions: Sequence[MissionData], obstacle) -> list[float]:
    """The safe distances of the bags that have ``obstacle`` (one, unless the bags disagree)."""
    found = {m.safe_distance for m in missions if m.safe_distance is not None
             and any(same_obstacle(obstacle, o) for o in m.obstacles)}
    return sorted(found)


def _velocity_of(missions: Sequence[MissionData], obstacle) -> np.ndarray | None:
    """The velocity (m/s) of ``obstacle`` (its position at t = 0) in the first bag that has it moving; None: still."""
    for m in missions:
        for index, other in enumerate(m.obstacles):
            if len(m.obstacle_velocities) and same_obstacle(obstacle, other) and np.any(m.obstacle_velocities[index]):
                return m.obstacle_velocities[index]
    return None


def _draw_tracks(ax, missions: Sequence[MissionData], obstacles, horizontal: bool) -> None:
    """Each moving obstacle's track from t = 0 to the last bag's end: dotted, its outline at the end dashed."""
    end = max((m.end_time for m in missions), default=0.0)
    for number, obstacle in enumerate(obstacles):
        velocity = _velocity_of(missions, obstacle)
        if velocity is None:
            continue
        _, centre, size = obstacle
        final = centre + velocity * end
        pick = (lambda p: (p[1], p[0])) if horizontal else (lambda p: (p[0], p[2]))
        (x0, y0), (x1, y1) = pick(centre), pick(final)
        ax.plot([x0, x1], [y0, y1], ":", color=OBSTACLE_COLOUR, lw=1.2,
                label=f"obstacle {number + 1} track, {np.linalg.norm(velocity):.2g} m/s")
        ax.add_patch(Circle((x1, y1), 0.5 * size[0], fill=False, ls="--", color=OBSTACLE_COLOUR, lw=1))


def _flowing(m: MissionData) -> bool:
    """Whether the bag recorded a current (a run in still water holds zeros, or nothing)."""
    return bool(m.current.size and np.any(m.current))


def _draw_current(ax, missions: Sequence[MissionData]) -> None:
    """The mean current of the bags that have one, as an arrow in the panel's corner (η right, ξ up)."""
    flowing = [m.current[in_mission(m)] for m in missions if _flowing(m)]
    if not flowing:
        return
    mean = np.concatenate(flowing).mean(axis=0)
    speed = float(np.hypot(mean[0], mean[1]))
    if speed == 0.0:
        return
    towards = math.degrees(math.atan2(mean[1], mean[0])) % 360.0
    ax.annotate("", xy=(0.08 + 0.08 * mean[1] / speed, 0.92 + 0.08 * mean[0] / speed), xytext=(0.08, 0.92),
                xycoords="axes fraction", arrowprops=dict(arrowstyle="->", color="tab:blue", lw=2))
    ax.text(0.18, 0.92, f"current {speed:.2f} m/s towards {towards:.0f}°", transform=ax.transAxes,
            color="tab:blue", fontsize=8, va="center")


def _waypoints(missions: Sequence[MissionData]) -> np.ndarray:
    return next((m.waypoints for m in missions if len(m.waypoints)), np.zeros((0, 3)))


def _draw_obstacles(ax, obstacles, horizontal: bool) -> None:
    """Each obstacle's outline in the horizontal (η right, ξ up) or the vertical (ξ right, ζ up) projection: a
    sphere a circle in both; a vertical cylinder a circle from above and a rectangle of its height from the side;
    a box a rectangle in both (the first build drew every shape as a sphere)."""
    style = dict(color=OBSTACLE_COLOUR, alpha=0.35, lw=1)
    for shape, centre, size in obstacles:
        if shape == "sphere" or (shape == "cylinder" and horizontal):
            xy = (centre[1], centre[0]) if horizontal else (centre[0], centre[2])
            ax.add_patch(Circle(xy, 0.5 * size[0], **style))
        elif horizontal:  # a box from above: η across, ξ up
            ax.add_patch(Rectangle((centre[1] - size[1] / 2, centre[0] - size[0] / 2), size[1], size[0], **style))
        else:             # a box or a cylinder from the side: ξ across, ζ up
            ax.add_patch(Rectangle((centre[0] - size[0] / 2, centre[2] - size[2] / 2), size[0], size[2], **style))


def _draw_safe_ring(ax, obstacle, safe_distance: float) -> None:
    """The horizontal outline the vehicle must keep out of: the obstacle grown by the safe distance (a box's
    grown outline is a rectangle with rounded corners of that radius)."""
    shape, centre, size = obstacle
    style = dict(fill=False, ls="--", lw=1.0, color=OBSTACLE_COLOUR, label=f"safe distance {safe_distance:g} m")
    if shape == "cube":
        ax.add_patch(FancyBboxPatch((centre[1] - size[1] / 2, centre[0] - size[0] / 2), size[1], size[0],
                                    boxstyle=f"round,pad={safe_distance}", **style))
    else:
        ax.add_patch(Circle((centre[1], centre[0]), 0.5 * size[0] + safe_distance, **style))


def closeup_grid(count: int) -> tuple[int, int]:
    """(rows, columns) of the close-ups: two rows (the paper's two obstacles in one column), more when many."""
    rows = 2 if count <= 4 else math.ceil(math.sqrt(count))
    return rows, max(1, math.ceil(count / rows))


def path_figure(missions: Sequence[MissionData]):
    """Fig. 3: 3-D path, horizontal projection, one close-up per obstacle (the path, every bag's track, the
    safe-distance outline, the contacts), vertical projection. Returns the figure (the caller closes it)."""
    obstacles = distinct_obstacles(missions)
    rows, columns = closeup_grid(len(obstacles))
    fig = _pyplot().figure(figsize=(15 + 5 * (columns - 1), 5 * max(rows, 2)))  # each close-up about 5 in tall
    grid = fig.add_gridspec(2, 3, width_ratios=(1.3, 1.0, 1.0 * columns))
    ax3d = fig.add_subplot(grid[0, 0], projection="3d")
    ax_v = fig.add_subplot(grid[1, 0])
    ax_h = fig.add_subplot(grid[:, 1])  # the path runs north-south: a tall panel keeps it at equal scale
    cells = grid[:, 2].subgridspec(rows, columns)
    zooms = [fig.add_subplot(cells[i % rows, i // rows]) for i in range(max(len(obstacles), 1))]
    waypoints = _waypoints(missions)
    # a moving obstacle's close-up is drawn in the frame moving with it: each track relative to it, where the
    # safe-distance ring means what it says (and the waypoints, which do not move with it, are left out)
    velocities = [_velocity_of(missions, obstacle) for obstacle in obstacles] + [None] * (len(zooms) - len(obstacles))
    for index, m in enumerate(missions):
        keep = in_mission(m)
        p, t = m.position[keep], m.t[keep]
        kw = dict(color=_colour(index), lw=1.2, label=m.name)
        ax3d.plot(p[:, 1], p[:, 0], p[:, 2], **kw)
        ax_h.plot(p[:, 1], p[:, 0], **kw)
        ax_v.plot(p[:, 0], p[:, 2], **kw)
        for ax, velocity in zip(zooms, velocities, strict=True):
            relative = p if velocity is None else p - t[:, None] * velocity[None, :]
            ax.plot(relative[:, 1], relative[:, 0], **kw)
    if len(waypoints):
        w = waypoints
        ax3d.plot(w[:, 1], w[:, 0], w[:, 2], "k--o", ms=3, lw=0.7, label="waypoints")
        ax_h.plot(w[:, 1], w[:, 0], "k--o", ms=4, lw=0.7, label="waypoints")
        ax_v.plot(w[:, 0], w[:, 2], "k--o", ms=4, lw=0.7, label="waypoints")
        for ax, velocity in zip(zooms, velocities, strict=True):
            if velocity is None:
                ax.plot(w[:, 1], w[:, 0], "k--o", ms=4, lw=0.7, label="waypoints")
    u, v = np.mgrid[0:2 * math.pi:24j, 0:math.pi:12j]
    for _, centre, size in obstacles:
        r = 0.5 * size[0]
        ax3d.plot_surface(centre[1] + r * np.cos(u) * np.sin(v), centre[0] + r * np.sin(u) * np.sin(v),
                          centre[2] + r * np.cos(v), color=OBSTACLE_COLOUR, alpha=0.4, linewidth=0)
    _draw_obstacles(ax_h, obstacles, horizontal=True)
    _draw_obstacles(ax_v, obstacles, horizontal=False)
    _draw_tracks(ax_h, missions, obstacles, horizontal=True)
    _draw_tracks(ax_v, missions, obstacles, horizontal=False)
    _draw_current(ax_h, missions)
    ax3d.set(xlabel="η east (m)", ylabel="ξ north (m)", zlabel="ζ depth (m)", title="3-D path")
    ax3d.invert_zaxis()
    ax_h.set(xlabel="η east (m)", ylabel="ξ north (m)", title="horizontal projection")
    ax_h.set_aspect("equal", adjustable="box")
    ax_v.set(xlabel="ξ north (m)", ylabel="ζ depth (m)", title="vertical projection")
    ax_v.invert_yaxis()
    contacts = [c.position for m in missions for c in (m.contacts or []) if np.all(np.isfinite(c.position))]
    for ax in (ax_h, *(z for z, velocity in zip(zooms, velocities, strict=True) if velocity is None)):
        if contacts:
            ax.plot([p[1] for p in contacts], [p[0] for p in contacts], "x", color=CONTACT_COLOUR, ms=8, mew=2,
                    label="contact")
    for number, ax in enumerate(zooms):
        if number < len(obstacles):
            obstacle = obstacles[number]
            shape, centre, size = obstacle
            _draw_obstacles(ax, [obstacle], horizontal=True)
            rings = _safe_distances(missions, obstacle)
            for safe in rings:
                _draw_safe_ring(ax, obstacle, safe)
            half = max(ZOOM_HALF_WIDTH, 0.5 * float(max(size[0], size[1])) + max(rings, default=0.0) + ZOOM_MARGIN)
            ax.set_xlim(centre[1] - half, centre[1] + half)
            ax.set_ylim(centre[0] - half, centre[0] + half)
            ax.set_aspect("equal")
            moving = velocities[number]
            ax.set(xlabel="η east (m)" + ("" if moving is None else ", relative"),
                   ylabel="ξ north (m)" + ("" if moving is None else ", relative"), title=f"obstacle {number + 1}"
                   + ("" if moving is None else f", {np.linalg.norm(moving):.2g} m/s: tracks relative to it")
                   + ("" if rings else " (safe distance not recorded)"))
            if rings:
                ax.legend(handles=[p for p in ax.patches if p.get_label().startswith("safe distance")],
                          loc="upper right", fontsize=7)
        else:
            ax.text(0.5, 0.5, "no obstacles", ha="center", va="center", transform=ax.transAxes)
            ax.set(title="obstacles")
    for ax in (ax_h, ax_v, *zooms):
        ax.grid(True, alpha=0.3)
    ax_h.legend(loc="lower center", bbox_to_anchor=(0.5, 1.04), fontsize=8)
    fig.tight_layout(h_pad=2.5)
    return fig


def _time_panels(rows: int, title: str):
    fig, axes = _pyplot().subplots(rows, 1, figsize=(11, 2.4 * rows), sharex=True)
    fig.suptitle(title)
    return fig, np.atleast_1d(axes)


def _finish(fig, axes):
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def _limit_lines(ax, limits: Sequence[tuple[float, str]]) -> None:
    """±value, dashed and labelled, for each (value, label) of ``limits`` (one, unless the runs differ)."""
    for (value, label), style in zip(limits, itertools.cycle(("--", ":", "-."))):
        for sign in (1, -1):
            ax.axhline(sign * value, color="k", ls=style, lw=0.8, label=label if sign > 0 else None)


def error_figure(missions: Sequence[MissionData]):
    """Fig. 4: y_e with the penalty y_ed, z_e, θ_e and ψ_e against time."""
    fig, axes = _time_panels(4, "path-following errors")
    for index, m in enumerate(missions):
        keep = in_mission(m)
        t, e, colour = m.t[keep], m.path_error[keep], _colour(index)
        axes[0].plot(t, e[:, 1], color=colour, lw=1, label=f"{m.name} y_e")
        axes[0].plot(t, m.cross_offset[keep], color=colour, lw=1, ls="--", label=f"{m.name} y_ed")
        axes[1].plot(t, e[:, 2], color=colour, lw=1, label=m.name)
        axes[2].plot(t, np.degrees(e[:, 3]), color=colour, lw=1, label=m.name)
        axes[3].plot(t, np.degrees(e[:, 4]), color=colour, lw=1, label=m.name)
    for ax, label in zip(axes, ("y_e, y_ed (m)", "z_e (m)", "θ_e (deg)", "ψ_e (deg)"), strict=True):
        ax.set_ylabel(label)
    return _finish(fig, axes)


def actuator_figure(missions: Sequence[MissionData]):
    """Fig. 5: propeller speed, stern-plane and rudder angles, with the fin limit of each run."""
    fig, axes = _time_panels(3, "actuators (applied)")
    for index, m in enumerate(missions):
        keep = in_mission(m)
        t, a, colour = m.t[keep], m.actuators[keep], _colour(index)
        axes[0].plot(t, a[:, 0], color=colour, lw=1, label=m.name)
        axes[1].plot(t, np.degrees(a[:, 1]), color=colour, lw=1, label=m.name)
        axes[2].plot(t, np.degrees(a[:, 2]), color=colour, lw=1, label=m.name)
    limits = distinct_fin_limits(missions)
    for ax in axes[1:]:
        _limit_lines(ax, [(math.degrees(limit), f"{fin_limit_text(limit)} limit") for limit in limits])
    for ax, label in zip(axes, ("n_p (rad/s)", "δ_s (deg)", "δ_r (deg)"), strict=True):
        ax.set_ylabel(label)
    return _finish(fig, axes)


def velocity_figure(missions: Sequence[MissionData]):
    """Fig. 6: u, v, w; q and r against q_d and r_d and the MPC bounds of the runs that had them; the
    stability-constraint value."""
    flowing = any(_flowing(m) for m in missions)
    fig, axes = _time_panels(7 if flowing else 6, "velocities, rate setpoints and the stability constraint"
                             + (", the current" if flowing else ""))
    for index, m in enumerate(missions):
        keep = in_mission(m)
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
    bounds = [m.rate_bounds for m in missions if m.rate_bounds is not None]
    for ax, column in ((axes[3], 0), (axes[4], 1)):
        _limit_lines(ax, [(bound, f"MPC bound ±{bound:g} rad/s") for bound in dict.fromkeys(b[column] for b in bounds)])
    labels = ("u (m/s)", "v (m/s)", "w (m/s)", "q (rad/s)", "r (rad/s)", "stability value")
    if flowing:
        for index, m in enumerate(missions):
            if _flowing(m):
                keep = in_mission(m)
                for column, style, axis in ((0, "-", "north"), (1, "--", "east"), (2, ":", "down")):
                    axes[6].plot(m.t[keep], m.current[keep, column], color=_colour(index), lw=1, ls=style,
                                 label=f"{m.name} {axis}")
        labels += ("current (m/s, world_ned)",)
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
    return _finish(fig, axes)


FIGURE_MAKERS = {"fig3": path_figure, "fig4": error_figure, "fig5": actuator_figure, "fig6": velocity_figure}


def write_figures(missions: Sequence[MissionData], out: Path) -> list[str]:
    """fig3.png ... fig6.png under ``out``; returns their names."""
    plt = _pyplot()
    for name, figure in FIGURE_MAKERS.items():
        fig = figure(missions)
        fig.savefig(out / f"{name}.png", dpi=DPI)
        plt.close(fig)
    return list(FIGURE_MAKERS)
