"""MuJoCo model -> viser geometry, as pure functions.

Nothing here touches viser: :func:`model_geoms` turns every geom of a compiled ``mujoco.MjModel`` into a
:class:`GeomSpec` (kind, size, colour, pose in its body's frame, and a triangle mesh where viser has no
primitive), and :func:`body_poses` turns a ``qpos`` trajectory into the world poses of the bodies. The scene
(:mod:`app.viewer.scene`) only reads these.

Colour follows MuJoCo's own rule: the geom's ``rgba``, unless it is the default (0.5, 0.5, 0.5, 1) and the
geom has a material, in which case the material's ``rgba``. (Preferring the material colour, as some
converters do, turns Hopper white: its geoms carry a white material but brown ``rgba``.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

GeomKind = Literal["plane", "sphere", "capsule", "ellipsoid", "cylinder", "box", "mesh"]

DEFAULT_GEOM_RGBA = (0.5, 0.5, 0.5, 1.0)
# MuJoCo shows geom groups 0-2 by default (mjVisOption.geomgroup = 1 1 1 0 0 0).
VISIBLE_GROUPS = (0, 1, 2)

_KIND_OF_TYPE: dict[int, GeomKind] = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}


@dataclass(frozen=True, eq=False)
class GeomSpec:
    """One geom, ready for the scene.

    ``size`` is MuJoCo's ``geom_size`` (half-sizes; for a capsule or cylinder: radius, half-length). ``pos`` and
    ``wxyz`` place the geom in its body's frame. ``vertices`` / ``faces`` are set for capsules and meshes
    (viser has no capsule primitive), ``None`` otherwise.
    """

    geom_id: int
    name: str
    body_id: int
    kind: GeomKind
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]
    visible: bool
    vertices: np.ndarray | None = None  # (V, 3) float32
    faces: np.ndarray | None = None  # (F, 3) uint32

    @property
    def rgb255(self) -> tuple[int, int, int]:
        """The colour as viser takes it."""
        return tuple(int(round(255 * min(max(c, 0.0), 1.0))) for c in self.rgba[:3])  # type: ignore[return-value]

    @property
    def opacity(self) -> float | None:
        """viser's opacity: ``None`` for an opaque geom."""
        return None if self.rgba[3] >= 1.0 else float(self.rgba[3])


def geom_rgba(model: mujoco.MjModel, geom_id: int) -> tuple[float, float, float, float]:
    """The colour MuJoCo draws ``geom_id`` with (see the module docstring)."""
    rgba = tuple(float(c) for c in model.geom_rgba[geom_id])
    material = int(model.geom_matid[geom_id])
    if material >= 0 and np.allclose(rgba, DEFAULT_GEOM_RGBA):
        rgba = tuple(float(c) for c in model.mat_rgba[material])
    return rgba  # type: ignore[return-value]


def lathe(profile: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed surface of revolution about z.

    ``profile`` is (P, 2) of (radius, z) from the top pole to the bottom pole (first and last radius 0).
    Faces wind counter-clockwise seen from outside, as three.js expects of a front face.
    """
    profile = np.asarray(profile, dtype=np.float64)
    rings = profile[1:-1]
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring_xyz = np.stack(
        [
            rings[:, :1] * np.cos(angles)[None, :],
            rings[:, :1] * np.sin(angles)[None, :],
            np.repeat(rings[:, 1:2], segments, axis=1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    top, bottom = 0, 1 + len(ring_xyz)
    vertices = np.concatenate([[[0.0, 0.0, profile[0, 1]]], ring_xyz, [[0.0, 0.0, profile[-1, 1]]]])

    def ring(i: int, j: np.ndarray) -> np.ndarray:
        return 1 + i * segments + (j % segments)

    j = np.arange(segments)
    faces = [np.stack([np.full(segments, top), ring(0, j), ring(0, j + 1)], axis=1)]
    for i in range(len(rings) - 1):
        a, b = ring(i, j), ring(i, j + 1)
        c, d = ring(i + 1, j), ring(i + 1, j + 1)
        faces += [np.stack([a, c, d], axis=1), np.stack([a, d, b], axis=1)]
    last = len(rings) - 1
    faces.append(np.stack([ring(last, j), np.full(segments, bottom), ring(last, j + 1)], axis=1))
    return vertices.astype(np.float32), np.concatenate(faces).astype(np.uint32)


def capsule_mesh(
    radius: float, half_length: float, segments: int = 20, cap_rings: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z: a cylinder of ``2 * half_length`` closed by two hemispheres of ``radius``."""
    phi = np.linspace(0.0, np.pi / 2, cap_rings + 1)  # from the pole to the equator
    top = np.stack([radius * np.sin(phi), half_length + radius * np.cos(phi)], axis=1)
    bottom = np.stack([radius * np.sin(phi[::-1]), -half_length - radius * np.cos(phi[::-1])], axis=1)
    return lathe(np.concatenate([top, bottom]), segments)


def geom_spec(model: mujoco.MjModel, geom_id: int) -> GeomSpec | None:
    """The :class:`GeomSpec` of one geom; ``None`` for the kinds not drawn (height fields, SDFs)."""
    kind = _KIND_OF_TYPE.get(int(model.geom_type[geom_id]))
    if kind is None:
        return None
    size = tuple(float(s) for s in model.geom_size[geom_id])
    rgba = geom_rgba(model, geom_id)
    vertices = faces = None
    if kind == "capsule":
        vertices, faces = capsule_mesh(size[0], size[1])
    elif kind == "mesh":
        mesh = int(model.geom_dataid[geom_id])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        vertices = np.array(model.mesh_vert[v0 : v0 + nv], dtype=np.float32)
        faces = np.array(model.mesh_face[f0 : f0 + nf], dtype=np.uint32)
    return GeomSpec(
        geom_id=geom_id,
        name=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id) or "",
        body_id=int(model.geom_bodyid[geom_id]),
        kind=kind,
        size=size,  # type: ignore[arg-type]
        pos=tuple(float(p) for p in model.geom_pos[geom_id]),  # type: ignore[arg-type]
        wxyz=tuple(float(q) for q in model.geom_quat[geom_id]),  # type: ignore[arg-type]
        rgba=rgba,
        visible=int(model.geom_group[geom_id]) in VISIBLE_GROUPS and rgba[3] > 0.0,
        vertices=vertices,
        faces=faces,
    )


def model_geoms(model: mujoco.MjModel) -> list[GeomSpec]:
    """Every drawable geom of ``model``, in geom order."""
    return [spec for g in range(model.ngeom) if (spec := geom_spec(model, g)) is not None]


def body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of every body along a trajectory: (positions [T, nbody, 3], quaternions wxyz [T, nbody, 4]).

    Forward kinematics only (``mj_kinematics``), so any ``qpos`` array of shape [T, nq] works, whatever
    produced it.
    """
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must have shape [T, {model.nq}], got {list(qpos.shape)}")
    data = mujoco.MjData(model)
    positions = np.empty((len(qpos), model.nbody, 3))
    quats = np.empty((len(qpos), model.nbody, 4))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        positions[t] = data.xpos
        quats[t] = data.xquat
    return positions, quats


def interpolate_poses(
    positions: np.ndarray, quats: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """Body poses at a fractional frame ``t`` (clamped to the trajectory): lerp and normalised quaternion lerp."""
    last = len(positions) - 1
    t = min(max(float(t), 0.0), float(last))
    i = min(int(t), last)
    frac = t - i
    if frac < 1e-9 or i == last:
        return positions[i], quats[i]
    pos = positions[i] + frac * (positions[i + 1] - positions[i])
    q0, q1 = quats[i], quats[i + 1]
    sign = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0.0, -1.0, 1.0)  # shortest way round
    q = q0 + frac * (sign * q1 - q0)
    return pos, q / np.linalg.norm(q, axis=1, keepdims=True)
