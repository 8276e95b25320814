"""The Foxglove layout shipped in ``docs/foxglove/auv-pathfollow.json`` (docs/design.md §16), built with the
SDK's own layout types (``foxglove.layouts``), so that what it writes is Foxglove's format, not a guess at it.

    .venv/bin/python -m auv_bringup.viewer_layout docs/foxglove/auv-pathfollow.json

Every panel names topics by the names the graph publishes, which are the names a bag records and the live
view and ``auv-replay --view`` serve: a 3-D view (the viewer's scene, the obstacles, the sonar's returns, the
contacts, in the ENU root ``world``, following the vehicle) beside plots of the path errors and the penalty,
the rudder and the stern plane against the fin limit, the surge speed and the rates against their setpoints.
The fin limit (``/viewer/fin_limit``) and the 3-D view's frames and scene exist only where the viewer serves;
a bag opened in Foxglove on its own shows the plots. test_viewer checks that every path resolves to a number
in a recorded bag or the view.
"""

from __future__ import annotations

import sys
from pathlib import Path

import foxglove.layouts as fl

from auv_bringup.viewer_scene import ENU_ROOT
from auv_bringup.viewer_settings import FIN_LIMIT_TOPIC, SCENE_TOPIC
from auv_common import interface

LAYOUT_NAME = "auv-pathfollow.json"
# where each fin's angle is in /auv/actuators' position[] (the JointState layout of docs/design.md §10)
STERN_PLANE = interface.ACTUATOR_JOINTS.index(interface.STERN_PLANE)
RUDDER = interface.ACTUATOR_JOINTS.index(interface.RUDDER)


def _series(value: str, label: str, color: str, dashed: bool = False) -> fl.PlotSeries:
    return fl.PlotSeries(value=value, label=label, color=color, line_style="dashed" if dashed else None)


def _plot(title: str, unit: str, *series: fl.PlotSeries) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=list(series), y_axis_label=unit, show_legend=True,
                                                           legend_display="top", is_synced=True))


def _fin_plot(title: str, index: int, symbol: str) -> fl.PlotPanel:
    a, c = interface.ACTUATORS, interface.ACTUATORS_COMMANDED
    return _plot(title, "rad",
                 _series(f"{a}.position[{index}]", f"{symbol} (applied)", "#1f77b4"),
                 _series(f"{c}.position[{index}]", f"{symbol} commanded", "#9ecae1", dashed=True),
                 _series(f"{FIN_LIMIT_TOPIC}.upper", "+δ_max", "#d62728", dashed=True),
                 _series(f"{FIN_LIMIT_TOPIC}.lower", "−δ_max", "#d62728", dashed=True))


def plots() -> list[fl.PlotPanel]:
    e, d, o, s = interface.PATH_ERROR, interface.AVOIDANCE, interface.ODOMETRY, interface.SETPOINT
    return [
        _plot("Path errors and the penalty", "m",
              _series(f"{e}.pose.position.y", "y_e cross-track", "#1f77b4"),
              _series(f"{e}.pose.position.z", "z_e vertical", "#2ca02c"),
              _series(f"{d}.point.y", "y_ed penalty", "#ff7f0e", dashed=True),
              _series(f"{d}.point.z", "z_ed penalty", "#8c564b", dashed=True)),
        _fin_plot("Rudder δ_r", RUDDER, "δ_r"),
        _fin_plot("Stern plane δ_s", STERN_PLANE, "δ_s"),
        _plot("Surge speed", "m/s",
              _series(f"{o}.twist.twist.linear.x", "u", "#1f77b4"),
              _series(f"{s}.twist.linear.x", "u_d", "#ff7f0e", dashed=True)),
        _plot("Yaw and pitch rates", "rad/s",
              _series(f"{o}.twist.twist.angular.z", "r", "#1f77b4"),
              _series(f"{s}.twist.angular.z", "r_d", "#ff7f0e", dashed=True),
              _series(f"{o}.twist.twist.angular.y", "q", "#2ca02c"),
              _series(f"{s}.twist.angular.y", "q_d", "#8c564b", dashed=True)),
    ]


def three_d() -> fl.ThreeDeePanel:
    topics = {SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
              interface.OBSTACLES: fl.BaseRendererRosMarkerTopicSettings(visible=True),
              interface.CONTACT: fl.BaseRendererRosMarkerTopicSettings(visible=True),
              interface.SONAR: fl.BaseRendererLaserScanTopicSettings(visible=True, point_size=6.0),
              interface.ODOMETRY: fl.BaseRendererPoseTopicSettings(visible=False)}  # the scene draws the hull
    return fl.ThreeDeePanel(title="Mission (ENU view of world_ned)", config=fl.ThreeDeeConfig(
        fixed_frame=ENU_ROOT, follow_tf=interface.BODY_FRAME, follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(distance=60.0, perspective=True, phi=50.0, theta_offset=0.0),
        topics=topics, layers={"grid": fl.BaseRendererGridLayerSettings(frame_id=ENU_ROOT, size=400.0,
                                                                          divisions=40.0)}))


def build_layout() -> fl.Layout:
    panels = plots()
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d()),
        fl.SplitItem(proportion=2, content=fl.StackContainer(
            title="Errors, fins, speed and rates", panels=[fl.StackItem(panel=p, size=1.0 / len(panels))
                                                           for p in panels]))]))


def layout_text() -> str:
    """The layout file's text: the SDK's JSON, one key per line for a readable diff."""
    import json

    return json.dumps(json.loads(build_layout().to_json()), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        sys.exit("usage: python -m auv_bringup.viewer_layout OUT.json")
    Path(argv[0]).parent.mkdir(parents=True, exist_ok=True)
    Path(argv[0]).write_text(layout_text(), encoding="utf-8")


if __name__ == "__main__":
    main()
