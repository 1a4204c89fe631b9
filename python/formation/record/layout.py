"""A Foxglove layout for recordings of a team: a 3D panel on /scene and /tf, plots of every
follower's e_l and e_phi and of the commanded speeds, and the safety states.

The JSON is Foxglove's layout file format (Layouts -> Import from file): panel configs by
id and a tree of splits. ``foxglove_layout.json`` beside this module is the layout for
robot1 .. robot4 (the diamond, or a 4-robot team); ``formation log layout`` writes one for
other namespaces."""

from __future__ import annotations

import json
from pathlib import Path

#: The layout shipped in the package.
SHIPPED = Path(__file__).resolve().parent / "foxglove_layout.json"
#: The namespaces SHIPPED is for.
SHIPPED_NAMESPACES = ["robot1", "robot2", "robot3", "robot4"]


def _path(topic_field: str, label: str) -> dict:
    return {"value": topic_field, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, paths: list) -> dict:
    return {"title": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "floating", "isSynced": True, "xAxisVal": "timestamp"}


def _three_d(followers: list) -> dict:
    topics = {"/scene": {"visible": True}}
    for ns in followers:   # each follower's estimate of its leader, off until asked for
        topics[f"/{ns}/formation/leader_pose"] = {"visible": False}
    return {
        "cameraState": {"distance": 14, "perspective": True, "phi": 45, "thetaOffset": 30, "target": [0, 0, 0],
                        "targetOffset": [0, 0, 0], "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.5,
                        "far": 5000},
        "followMode": "follow-none",
        "followTf": "world",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.5}},
        "topics": topics,
        "layers": {"grid": {"visible": True, "frameLocked": True, "label": "Grid (1 m)", "instanceId": "grid",
                            "layerId": "foxglove.Grid", "frameId": "world", "size": 20, "divisions": 20,
                            "lineWidth": 1, "color": "#248eff", "position": [0, 0, 0], "rotation": [0, 0, 0],
                            "order": 1}},
    }


def foxglove_layout(namespaces: list[str]) -> dict:
    """The layout for robots with these namespaces (the first is the leader: no errors)."""
    followers = namespaces[1:]
    config = {
        "3D!formation": _three_d(followers),
        "Plot!e_l": _plot("e_l = l_d - l [m]", [_path(f"/{ns}/formation/error.e_l", ns) for ns in followers]),
        "Plot!e_phi": _plot("e_phi = phi_d - phi [rad]",
                            [_path(f"/{ns}/formation/error.e_phi", ns) for ns in followers]),
        "Plot!v": _plot("commanded v [m/s]",
                        [_path(f"/{ns}/formation/command.twist.linear.x", ns) for ns in namespaces]),
        "StateTransitions!state": {"paths": [{"value": f"/{ns}/formation/state.mode", "timestampMethod":
                                              "receiveTime", "label": ns} for ns in namespaces], "isSynced": True},
    }
    tree = {"direction": "row", "first": "3D!formation", "splitPercentage": 50,
            "second": {"direction": "column", "splitPercentage": 30, "first": "Plot!e_l",
                       "second": {"direction": "column", "splitPercentage": 40, "first": "Plot!e_phi",
                                  "second": {"direction": "column", "splitPercentage": 50, "first": "Plot!v",
                                             "second": "StateTransitions!state"}}}}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": tree}


def layout_text(namespaces: list[str]) -> str:
    return json.dumps(foxglove_layout(namespaces), indent=2) + "\n"


def topics_used(layout: dict) -> set[str]:
    """Every topic a layout's panels read."""
    out = set()
    for cfg in layout["configById"].values():
        out.update(cfg.get("topics", {}))
        for p in cfg.get("paths", []):
            out.add(p["value"].split(".")[0])
    return out
