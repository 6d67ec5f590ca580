"""The three coloured objects of Sec. III-A (composer Entities)."""

from __future__ import annotations

from dm_control import composer, mjcf

from replication.sim.colours import COLOURS


def flat_material(root: mjcf.RootElement, name: str, rgba) -> mjcf.Element:
    return root.asset.add("material", name=name, rgba=rgba, emission=1, specular=0, shininess=0, reflectance=0)


class ColouredObject(composer.Entity):
    """An upright puck in a flat colour; its geom is what the palm must touch."""

    def _build(self, name: str, radius: float, height: float) -> None:
        if name not in COLOURS or name == "palm":
            raise ValueError(f"object={name!r} is not allowed: expected one of {sorted(set(COLOURS) - {'palm'})}")
        self._mjcf_root = mjcf.RootElement(model=name)
        material = flat_material(self._mjcf_root, "flat", COLOURS[name])
        self._geom = self._mjcf_root.worldbody.add(
            "geom", name="puck", type="cylinder", size=(radius, height / 2), pos=(0, 0, height / 2),
            material=material, contype=0, conaffinity=0)
        self.colour = name

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def geom(self) -> mjcf.Element:
        return self._geom
