"""The table arena of Sec. III-A: floor, lights and a round table (composer Arena)."""

from __future__ import annotations

from dm_control import composer

from replication.config import SceneConfig
from replication.sim.geometry import look_at_axes

#: The overview camera of Fig. 3 (centre panel): across the table, facing both robots.
OVERVIEW_POSITION = (1.05, 0.85, 1.7)
OVERVIEW_TARGET = (0.05, -0.35, 0.72)

#: Geom group of robot bodies and arm links.  MuJoCo draws groups 0-2 by
#: default, so perception renders (the robots' cameras) skip the bodies and a
#: robot's torso never hides the other's palm; overview renders switch it on.
BODY_GROUP = 3


class TableArena(composer.Arena):
    """A floor, two lights and the round table.  Objects and robots attach to it."""

    def _build(self, scene: SceneConfig, name: str = "table_scene") -> None:
        super()._build(name=name)
        root = self._mjcf_root
        root.option.gravity = (0, 0, 0)  # arms are driven kinematically; nothing should fall
        root.visual.quality.offsamples = 0  # no multisampling: colour thresholds see exact colours
        root.visual.quality.numslices = 64  # finely tessellated spheres: the palm's centroid is the ellipse's
        root.visual.headlight.ambient = (0.35, 0.35, 0.35)
        root.visual.headlight.diffuse = (0.5, 0.5, 0.5)
        root.asset.add("texture", name="grid", type="2d", builtin="checker", width=256, height=256,
                       rgb1=(0.30, 0.32, 0.36), rgb2=(0.26, 0.28, 0.31))
        root.asset.add("material", name="floor", texture="grid", texrepeat=(6, 6), specular=0, reflectance=0)
        root.asset.add("material", name="table", rgba=(0.55, 0.45, 0.35, 1), specular=0, shininess=0)
        self._floor = root.worldbody.add("geom", name="floor", type="plane", size=(3, 3, 0.1), material="floor",
                                         contype=0, conaffinity=0)
        half = scene.table_thickness / 2
        self._table = root.worldbody.add(
            "geom", name="table_top", type="cylinder", size=(scene.table_radius, half),
            pos=(0, 0, scene.table_height - half), material="table", contype=0, conaffinity=0)
        root.worldbody.add("geom", name="table_leg", type="cylinder", size=(0.05, (scene.table_height - 2 * half) / 2),
                           pos=(0, 0, (scene.table_height - 2 * half) / 2), material="table", contype=0, conaffinity=0)
        self._overview = root.worldbody.add("camera", name="overview", pos=OVERVIEW_POSITION, fovy=45,
                                            xyaxes=look_at_axes(OVERVIEW_POSITION, OVERVIEW_TARGET))
        root.worldbody.add("light", name="top_light", pos=(0, 0, 3), dir=(0, 0, -1), diffuse=(0.5, 0.5, 0.5),
                           castshadow=False)

    @property
    def overview_camera(self):
        return self._overview

    @property
    def table(self):
        """The table-top geom."""
        return self._table
