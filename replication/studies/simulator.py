"""The simulator of Sec. III-A (Fig. 3): the scene's table and the colour detections in both robots' views."""

from __future__ import annotations

import pandas as pd

from replication.engine.pipeline import Stage
from replication.engine.tables import Table, tables_stage
from replication.experiments import scene_views


def detections_table(frames: scene_views.ViewerFrames) -> pd.DataFrame:
    """Fig. 3's colour detections: per robot's view and detected thing, the centroid, visibility and pixel count."""
    return pd.DataFrame([{"robot": who, "detected": name, "u_px": float(det.uv[0]), "v_px": float(det.uv[1]),
                          "visible": bool(det.visible), "pixels": int(det.pixels)}
                         for who, frame in (("demonstrator", frames.demonstrator), ("observer", frames.observer))
                         for name, det in frame.detections.items()])


def observer_detected(frames: scene_views.ViewerFrames) -> int:
    """How many of the palm and objects the observer's colour processing finds in its view."""
    return sum(d.visible for d in frames.observer.detections.values())


#: The report section this study fills.
SECTION = "simulator"
SCRIPT = "replication/studies/simulator.py"
TABLES = (
    Table("fig3_detections", "viewer-frames", detections_table, show=False,
          caption="Fig. 3's colour detections: each robot's view, the detected palm and objects, their centroids "
                  "and pixel counts."),
)
STAGES = (
    Stage("scene", lambda ctx: scene_views.scene_table(ctx.config), reads=("scene",)),
    tables_stage("write-simulator", SECTION, SCRIPT, TABLES),
)
