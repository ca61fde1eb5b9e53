"""A model's geoms as viser scene nodes under one prefix, and the per-frame pose update.

Node names are fixed: ``{prefix}/b{body}`` is a frame per body that has geoms (placed in world coordinates
each frame), ``{prefix}/b{body}/g{geom}`` its geoms at their fixed local pose. Showing another episode of the
same env moves the same nodes; another env first :meth:`ModelScene.remove` s them. So loading many episodes
never grows the scene.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from app.viewer.fastpath import pose_writer
from app.viewer.geometry import GeomSpec

# The ground grid's lines: MuJoCo draws the floor with a checker texture; a grid with 0.5 m cells and 2 m
# sections keeps that sense of scale and speed.
GRID_CELL = 0.5
GRID_SECTION = 2.0
INFINITE_PLANE = 50.0  # a plane of size 0 is infinite in MuJoCo


class SceneApi(Protocol):
    """The part of ``viser.SceneApi`` (server- or client-scoped) this module uses."""

    def add_frame(self, name: str, show_axes: bool = ..., **kwargs: Any) -> Any: ...
    def add_grid(self, name: str, width: float = ..., height: float = ..., **kwargs: Any) -> Any: ...
    def add_icosphere(self, name: str, radius: float = ..., color: Any = ..., **kwargs: Any) -> Any: ...
    def add_box(self, name: str, color: Any = ..., dimensions: Any = ..., **kwargs: Any) -> Any: ...
    def add_cylinder(
        self, name: str, radius: float = ..., height: float = ..., color: Any = ..., **kwargs: Any
    ) -> Any: ...
    def add_mesh_simple(self, name: str, vertices: np.ndarray, faces: np.ndarray, **kwargs: Any) -> Any: ...


def geom_node_name(prefix: str, spec: GeomSpec) -> str:
    return f"{prefix}/b{spec.body_id}/g{spec.geom_id}"


def add_geom(scene: SceneApi, name: str, spec: GeomSpec) -> Any:
    """One viser node for one geom, at its pose in its body's frame; returns the handle."""
    common: dict[str, Any] = dict(position=spec.pos, wxyz=spec.wxyz, visible=spec.visible)
    look: dict[str, Any] = dict(color=spec.rgb255, opacity=spec.opacity)
    sx, sy, sz = spec.size
    if spec.kind == "plane":
        infinite = sx <= 0.0 or sy <= 0.0
        width = 2 * INFINITE_PLANE if sx <= 0.0 else 2 * sx
        height = 2 * INFINITE_PLANE if sy <= 0.0 else 2 * sy
        return scene.add_grid(
            name,
            width=width,
            height=height,
            plane="xy",
            infinite_grid=infinite,
            cell_size=GRID_CELL,
            section_size=GRID_SECTION,
            cell_color=tuple(int(c * 0.8) for c in spec.rgb255),
            section_color=tuple(int(c * 0.6) for c in spec.rgb255),
            plane_color=spec.rgb255,
            plane_opacity=spec.rgba[3],
            shadow_opacity=0.2,
            **common,
        )
    if spec.kind == "sphere":
        return scene.add_icosphere(name, radius=sx, subdivisions=3, **look, **common)
    if spec.kind == "ellipsoid":
        return scene.add_icosphere(name, radius=1.0, subdivisions=3, scale=(sx, sy, sz), **look, **common)
    if spec.kind == "box":
        return scene.add_box(name, dimensions=(2 * sx, 2 * sy, 2 * sz), **look, **common)
    if spec.kind == "cylinder":
        return scene.add_cylinder(name, radius=sx, height=2 * sy, **look, **common)
    if spec.kind in ("capsule", "mesh"):
        assert spec.vertices is not None and spec.faces is not None
        return scene.add_mesh_simple(name, spec.vertices, spec.faces, **look, **common)
    raise ValueError(f"no viser node for geom kind {spec.kind!r}")


class ModelScene:
    """The nodes of one model in one scene (viser's server scene or a client's), and its pose update."""

    def __init__(self, scene: SceneApi, specs: list[GeomSpec], prefix: str = "/vdfp") -> None:
        self.prefix = prefix
        self.specs = specs
        self._root = scene.add_frame(prefix, show_axes=False)
        self.body_ids = sorted({s.body_id for s in specs})
        self.bodies: dict[int, Any] = {
            b: scene.add_frame(f"{prefix}/b{b}", show_axes=False) for b in self.body_ids
        }
        self.geoms: dict[int, Any] = {s.geom_id: add_geom(scene, geom_node_name(prefix, s), s) for s in specs}
        # The world body never moves; only the others are updated each frame.
        self._moving = np.array([b for b in self.body_ids if b != 0], dtype=np.int64)
        self._writers = [pose_writer(self.bodies[int(b)]) for b in self._moving]
        self._removed = False

    def set_poses(self, positions: np.ndarray, quats: np.ndarray) -> None:
        """Place every moving body: ``positions`` [nbody, 3] and ``quats`` [nbody, 4] (wxyz), world frame."""
        pos = positions[self._moving].tolist()
        quat = quats[self._moving].tolist()
        for write, p, q in zip(self._writers, pos, quat):
            write(p, q)

    def remove(self) -> None:
        """Remove every node of this model (the prefix's whole subtree)."""
        if not self._removed:
            self._removed = True
            self._root.remove()
