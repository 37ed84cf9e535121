"""The Foxglove layout of a run: its N vehicles' plots, the 3D view of the poses, the diagnostics.

A Foxglove layout names every plotted topic, so it depends on N; each run's
directory gets the layout of its own N (``foxglove_layout.json``, beside the
bag, which rosbag2 ignores). Plots use the header stamp, which is the log time
too: the simulated time in lockstep, the wall clock in realtime mode.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

FILE_NAME = "foxglove_layout.json"


def _plot(title: str, field: str, num_vehicles: int, namespace: str) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {"value": f"{namespace}/vehicle_{i}/state.{field}", "enabled": True, "timestampMethod": "headerStamp", "label": f"vehicle {i}"}
            for i in range(1, num_vehicles + 1)
        ],
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": num_vehicles <= 10,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": False,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    }


def layout(num_vehicles: int, namespace: str = "/platoon") -> dict[str, Any]:
    """The layout for a platoon of ``num_vehicles`` in ``namespace``."""
    view = {
        "followTf": "platoon",
        "followMode": "follow-none",
        "scene": {},
        "transforms": {},
        "topics": {f"{namespace}/poses": {"visible": True, "type": "arrow", "arrowScale": [1, 0.15, 0.15]}},
        "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "frameId": "platoon", "size": 200, "divisions": 40}},
        "cameraState": {
            "distance": 60,
            "perspective": True,
            "phi": 50,
            "thetaOffset": 90,
            "targetOffset": [0, 0, 0],
            "target": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
        },
    }
    diagnostics = {"minLevel": 0, "pinnedIds": [], "hardwareIdFilter": "", "topicToRender": "/diagnostics", "sortByLevel": True}
    return {
        "configById": {
            "3D!platoon": view,
            "Plot!spacing": _plot("Spacing error \u0394_i [m]", "spacing_error", num_vehicles, namespace),
            "Plot!velocity": _plot("Velocity v_i [m/s]", "velocity", num_vehicles, namespace),
            "DiagnosticSummary!vehicles": diagnostics,
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "first": {"direction": "column", "first": "3D!platoon", "second": "DiagnosticSummary!vehicles", "splitPercentage": 65},
            "second": {"direction": "column", "first": "Plot!spacing", "second": "Plot!velocity", "splitPercentage": 50},
            "splitPercentage": 40,
        },
    }


def write_layout(directory: Path, num_vehicles: int, namespace: str = "/platoon") -> Path:
    """Write the run's layout into its directory."""
    path = Path(directory) / FILE_NAME
    path.write_text(json.dumps(layout(num_vehicles, namespace), indent=2) + "\n")
    return path
