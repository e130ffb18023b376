"""The static part of a recording: view coordinates, the floor, one mesh per visible robot
geom (in its body's frame) and the per-entity styles (skeleton colours, series names)."""

from __future__ import annotations

import functools
from collections.abc import Callable

import mujoco
import numpy as np
import rerun as rr
import trimesh

from topo_nao.observe.records import SceneInfo
from topo_nao.recording.paths import COORDINATE_NAMES, entity_path

_ROBOT_COLORS = ((230, 120, 40), (40, 150, 230), (120, 200, 80), (200, 80, 200))
_SERIES_COLORS = {"writhe": (230, 120, 40), "center_1": (40, 150, 230), "center_2": (230, 80, 120),
                  "density": (120, 200, 80)}
_FLOOR_HALF_SIZE = 2.0  # [m]
_FLOOR_GRID_STEP = 0.25  # [m]
_FLOOR_RGBA = (0.2, 0.3, 0.4, 1.0)
_SKELETON_RADIUS = 0.004  # [m]
_SPHERE_SUBDIVISIONS = 2
_CAPSULE_COUNT = (16, 16)
_CYLINDER_SECTIONS = 24


def _geom_mesh(model: mujoco.MjModel, geom: int) -> trimesh.Trimesh | None:
    """Display mesh of one geom in its own frame, or None for types not drawn (planes,
    height fields, SDFs). Primitive shapes are made once per type and size (a scene's two
    Naos share theirs; so do the runs of one process): callers must not change them."""
    kind = int(model.geom_type[geom])
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh_id = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
        f0, nf = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf], process=False)
    return _primitive_mesh(kind, tuple(float(x) for x in model.geom_size[geom]))


@functools.lru_cache(maxsize=512)
def _primitive_mesh(kind: int, size: tuple[float, float, float]) -> trimesh.Trimesh | None:
    """The display mesh of a primitive geom type of MuJoCo's ``size`` (or None)."""
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=size[0])
    elif kind == G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=1.0)
        mesh.apply_scale(size[:3])
    elif kind == G.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=_CAPSULE_COUNT)
    elif kind == G.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_CYLINDER_SECTIONS)
        mesh.unmerge_vertices()  # flat caps: one normal per face corner
    elif kind == G.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(size[:3]))
        mesh.unmerge_vertices()
    else:
        return None
    mesh.vertex_normals  # noqa: B018 - computed once, with the mesh
    return mesh


def _geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The geom's colour as MuJoCo draws it: its material's unless the geom sets its own."""
    rgba = np.array(model.geom_rgba[geom], dtype=float)
    material = model.geom_matid[geom]
    if material >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        rgba = np.array(model.mat_rgba[material], dtype=float)
    return rgba


def _mesh3d(mesh: trimesh.Trimesh, pos: np.ndarray, quat_wxyz: np.ndarray, rgba) -> rr.Mesh3D:
    """Mesh3D of ``mesh`` moved by the pose (pos [m], quaternion wxyz) into the parent frame."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat_wxyz, dtype=float))
    rot = rot.reshape(3, 3)
    vertices = np.asarray(mesh.vertices) @ rot.T + pos
    normals = np.asarray(mesh.vertex_normals) @ rot.T
    return rr.Mesh3D(
        vertex_positions=vertices.astype(np.float32),
        triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
        vertex_normals=normals.astype(np.float32),
        albedo_factor=np.asarray(rgba, dtype=np.float32),
    )


def log_world(rec: rr.RecordingStream) -> None:
    """View coordinates (+Z up), the 4 m floor tile and its 0.25 m grid, all static."""
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    h = _FLOOR_HALF_SIZE
    floor = trimesh.creation.box(extents=(2 * h, 2 * h, 0.002))
    floor.unmerge_vertices()
    floor_mesh = _mesh3d(floor, np.array([0.0, 0.0, -0.0011]), np.array([1.0, 0.0, 0.0, 0.0]), _FLOOR_RGBA)
    rec.log("world/floor", floor_mesh, static=True)  # top face 0.1 mm under z = 0
    ticks = np.arange(-h, h + 1e-9, _FLOOR_GRID_STEP)
    lines = [np.array([[t, -h, 0.0], [t, h, 0.0]]) for t in ticks]
    lines += [np.array([[-h, t, 0.0], [h, t, 0.0]]) for t in ticks]
    rec.log("world/floor/grid", rr.LineStrips3D(lines, colors=(200, 200, 200), radii=0.0015), static=True)


def log_geoms(rec: rr.RecordingStream, model: mujoco.MjModel, body_entity: dict[int, str],
              owner: Callable[[str], tuple[str | None, str]]) -> list[str]:
    """One static Mesh3D per visible geom of the bodies in ``body_entity`` (body id →
    entity), in its body's frame, named by ``owner(geom name)[1]`` (``geom_<id>`` when
    unnamed). Returns the geom entities in geom order."""
    entities: list[str] = []
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if body not in body_entity:
            continue  # the world body (floor) or a body of no robot
        rgba = _geom_rgba(model, geom)
        if rgba[3] <= 0.0:
            continue
        mesh = _geom_mesh(model, geom)
        if mesh is None:
            continue
        name = model.geom(geom).name
        _, rest = owner(name)
        part = rest if name else f"geom_{geom}"
        entity = body_entity[body] + "/" + rr.escape_entity_path_part(part)
        mesh3d = _mesh3d(mesh, model.geom_pos[geom], model.geom_quat[geom], rgba)
        rec.log(entity, mesh3d, static=True)
        entities.append(entity)
    return entities


def log_styles(rec: rr.RecordingStream, scene: SceneInfo) -> None:
    """Skeleton colours and widths per robot; series names and colours per pair."""
    for k, robot in enumerate(scene.robots):
        color = _ROBOT_COLORS[k % len(_ROBOT_COLORS)]
        style = rr.LineStrips3D.from_fields(colors=[color], radii=[_SKELETON_RADIUS])
        rec.log(entity_path("world", robot, "skeleton"), style, static=True)
    for info in scene.pairs:
        for coordinate in COORDINATE_NAMES:
            target = coordinate.endswith("_target")
            color = _SERIES_COLORS[coordinate.removesuffix("_target")]
            if target:
                color = tuple(int(0.5 * c + 0.5 * 160) for c in color)  # paler
            rec.log(entity_path("topology", info.name, coordinate),
                    rr.SeriesLines(names=coordinate, colors=color, widths=1.0 if target else 2.0),
                    static=True)  # fmt: skip
