"""The conversion of MuJoCo geoms to viser geometry, and of qpos to body poses (pure functions)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest

from app.viewer.geometry import (
    body_poses,
    capsule_mesh,
    geom_rgba,
    interpolate_poses,
    model_geoms,
)
from app.viewer.models import env_model
from app.viewer.scene import ModelScene
from vdfp.envs import ENVS, UnknownEnvError

ENV_IDS = list(ENVS)

KIND_OF_TYPE = {int(t): kind for t, kind in (
    (mujoco.mjtGeom.mjGEOM_PLANE, "plane"), (mujoco.mjtGeom.mjGEOM_SPHERE, "sphere"),
    (mujoco.mjtGeom.mjGEOM_CAPSULE, "capsule"), (mujoco.mjtGeom.mjGEOM_ELLIPSOID, "ellipsoid"),
    (mujoco.mjtGeom.mjGEOM_CYLINDER, "cylinder"), (mujoco.mjtGeom.mjGEOM_BOX, "box"),
    (mujoco.mjtGeom.mjGEOM_MESH, "mesh"))}
METHOD_OF_KIND = {"plane": "add_grid", "sphere": "add_icosphere", "ellipsoid": "add_icosphere",
                  "box": "add_box", "cylinder": "add_cylinder", "capsule": "add_mesh_simple",
                  "mesh": "add_mesh_simple"}


class RecordingScene:
    """Stands in for viser's SceneApi: records each add_* call and hands back a handle."""

    class Handle:
        def __init__(self, scene: RecordingScene, name: str) -> None:
            self.scene, self.name = scene, name
            self.position, self.wxyz = np.zeros(3), np.array([1.0, 0, 0, 0])

        def remove(self) -> None:
            self.scene.removed.append(self.name)

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, dict[str, Any]]] = []
        self.removed: list[str] = []

    def __getattr__(self, method: str):
        if not method.startswith("add_"):
            raise AttributeError(method)

        def add(name: str, *args: Any, **kwargs: Any) -> RecordingScene.Handle:
            if args:  # add_mesh_simple(name, vertices, faces)
                kwargs.update(vertices=args[0], faces=args[1])
            self.calls.append((method, name, kwargs))
            return RecordingScene.Handle(self, name)

        return add


def mujoco_colour(model: mujoco.MjModel, g: int) -> np.ndarray:
    """MuJoCo's rule, written out independently of the code under test."""
    rgba = model.geom_rgba[g]
    if model.geom_matid[g] >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
        return model.mat_rgba[model.geom_matid[g]]
    return rgba


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_geom_specs_match_the_model(env_id: str) -> None:
    model = env_model(env_id).model
    specs = model_geoms(model)
    assert [s.geom_id for s in specs] == list(range(model.ngeom))
    for spec in specs:
        g = spec.geom_id
        assert spec.kind == KIND_OF_TYPE[int(model.geom_type[g])]
        assert spec.body_id == model.geom_bodyid[g]
        np.testing.assert_allclose(spec.size, model.geom_size[g])
        np.testing.assert_allclose(spec.pos, model.geom_pos[g])
        np.testing.assert_allclose(spec.wxyz, model.geom_quat[g])
        np.testing.assert_allclose(spec.rgba, mujoco_colour(model, g))
        assert spec.visible


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_scene_nodes_match_the_model(env_id: str) -> None:
    model = env_model(env_id).model
    scene = RecordingScene()
    ModelScene(scene, model_geoms(model), prefix="/vdfp")
    geoms = [c for c in scene.calls if c[0] != "add_frame"]
    assert len(geoms) == model.ngeom
    bodies_with_geoms = set(model.geom_bodyid.tolist())
    frames = [name for method, name, _ in scene.calls if method == "add_frame"]
    assert frames == ["/vdfp"] + [f"/vdfp/b{b}" for b in sorted(bodies_with_geoms)]
    for g, (method, name, kw) in enumerate(geoms):
        kind = KIND_OF_TYPE[int(model.geom_type[g])]
        size = model.geom_size[g]
        assert method == METHOD_OF_KIND[kind]
        assert name == f"/vdfp/b{model.geom_bodyid[g]}/g{g}"
        rgb = 255 * mujoco_colour(model, g)[:3]
        if kind == "plane":
            np.testing.assert_allclose(kw["plane_color"], rgb, atol=0.51)
            assert (kw["width"], kw["height"]) == pytest.approx((2 * size[0], 2 * size[1]))
            continue
        np.testing.assert_allclose(kw["color"], rgb, atol=0.51)
        assert kw["opacity"] is None
        np.testing.assert_allclose(kw["position"], model.geom_pos[g])
        np.testing.assert_allclose(kw["wxyz"], model.geom_quat[g])
        if kind == "capsule":
            v = kw["vertices"]
            radius = np.hypot(v[:, 0], v[:, 1]).max()
            assert radius == pytest.approx(size[0], rel=1e-5)
            assert v[:, 2].max() == pytest.approx(size[1] + size[0], rel=1e-5)
            assert v[:, 2].min() == pytest.approx(-size[1] - size[0], rel=1e-5)
        elif kind == "sphere":
            assert kw["radius"] == pytest.approx(size[0])


def test_hopper_keeps_its_geom_colour_over_its_white_material() -> None:
    model = env_model("Hopper-v5").model
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "torso_geom")
    assert model.geom_matid[torso] >= 0 and np.allclose(model.mat_rgba[model.geom_matid[torso]], 1.0)
    assert geom_rgba(model, torso) == pytest.approx((0.8, 0.6, 0.4, 1.0))


PRIMITIVES_XML = """
<mujoco>
  <asset>
    <material name="red" rgba="1 0 0 1"/>
    <mesh name="tetra" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <body name="b" pos="0 0 1">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.2 0.3" material="red"/>
      <geom name="ball" type="sphere" size="0.25" material="red" rgba="0 0 1 0.5"/>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="can" type="cylinder" size="0.1 0.4" pos="1 0 0"/>
      <geom name="tetra" type="mesh" mesh="tetra"/>
      <geom name="hidden" type="sphere" size="0.1" group="4"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_every_primitive_kind_and_the_colour_rule() -> None:
    model = mujoco.MjModel.from_xml_string(PRIMITIVES_XML)
    specs = {s.name: s for s in model_geoms(model)}
    assert specs["box"].rgba == pytest.approx((1, 0, 0, 1))  # default rgba + material: the material's
    assert specs["ball"].rgba == pytest.approx((0, 0, 1, 0.5))  # own rgba wins over the material
    assert specs["ball"].opacity == pytest.approx(0.5)
    assert specs["egg"].rgba == pytest.approx((0.5, 0.5, 0.5, 1))  # no material: the default grey
    assert not specs["hidden"].visible
    assert specs["tetra"].vertices is not None and len(specs["tetra"].faces) == 4
    scene = RecordingScene()
    ModelScene(scene, list(specs.values()))
    calls = {name.rsplit("/", 1)[1]: (method, kw) for method, name, kw in scene.calls}
    gid = {n: s.geom_id for n, s in specs.items()}
    assert calls[f"g{gid['ground']}"][0] == "add_grid" and calls[f"g{gid['ground']}"][1]["infinite_grid"]
    method, kw = calls[f"g{gid['box']}"]
    assert method == "add_box" and kw["dimensions"] == pytest.approx((0.2, 0.4, 0.6))
    method, kw = calls[f"g{gid['egg']}"]
    assert method == "add_icosphere" and kw["scale"] == pytest.approx((0.1, 0.2, 0.3))
    method, kw = calls[f"g{gid['can']}"]
    assert method == "add_cylinder" and (kw["radius"], kw["height"]) == pytest.approx((0.1, 0.8))
    assert calls[f"g{gid['hidden']}"][1]["visible"] is False


def test_capsule_mesh_is_closed_and_faces_outward() -> None:
    radius, half = 0.05, 0.3
    vertices, faces = capsule_mesh(radius, half)
    tri = vertices[faces].astype(np.float64)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    exact = np.pi * radius**2 * 2 * half + 4 / 3 * np.pi * radius**3
    assert 0.95 * exact < volume < exact  # positive: counter-clockwise seen from outside
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # watertight


def test_body_poses_are_mujocos_forward_kinematics(random_qpos) -> None:
    env = env_model("Ant-v5")
    qpos, _ = random_qpos("Ant-v5", steps=5)
    positions, quats = body_poses(env.model, qpos)
    data = mujoco.MjData(env.model)
    data.qpos[:] = qpos[-1]
    mujoco.mj_forward(env.model, data)
    np.testing.assert_allclose(positions[-1], data.xpos, atol=1e-12)
    np.testing.assert_allclose(quats[-1], data.xquat, atol=1e-12)
    with pytest.raises(ValueError, match="qpos must have shape"):
        body_poses(env.model, qpos[:, :3])


def test_interpolated_poses_lie_between_frames(random_qpos) -> None:
    env = env_model("HalfCheetah-v5")
    positions, quats = body_poses(env.model, random_qpos("HalfCheetah-v5", steps=3)[0])
    pos, quat = interpolate_poses(positions, quats, 0.5)
    np.testing.assert_allclose(pos, (positions[0] + positions[1]) / 2)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0)
    end_pos, _ = interpolate_poses(positions, quats, 99.0)
    np.testing.assert_allclose(end_pos, positions[-1])


def test_only_allow_listed_envs_have_models() -> None:
    with pytest.raises(UnknownEnvError):
        env_model("os:system")
