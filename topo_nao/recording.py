"""Rerun recording of a run: the only module of topo-nao that imports rerun.

:class:`RerunRecorder` implements :class:`topo_nao.observation.Recorder`. It writes one
``.rrd`` file (streamed while the run goes on) with a default blueprint.

Entity paths (each part escaped with ``rr.escape_entity_path_part``, so a pair named
``hold`` gives ``topology/hold/writhe`` and the robot pair ``a|b`` gives ``tangles/a\\|b``)::

    world                               view coordinates (right-handed, +Z up), static
    world/floor                         4 m x 4 m floor tile (Mesh3D), static
    world/floor/grid                    0.25 m grid lines (LineStrips3D), static
    world/<robot>/<body>                Transform3D per frame: the body's world pose
                                        (flat: every body directly under world/<robot>)
    world/<robot>/<body>/<geom>         Mesh3D, static, in the body frame
    world/<robot>/skeleton              LineStrips3D per frame, one strip per segment
    topology/<pair>/writhe_matrix       Tensor (n1, n2) per frame: T
    topology/<pair>/desired_matrix      Tensor (n1, n2) per frame: T_d
    topology/<pair>/<coordinate>        Scalars per frame, <coordinate> one of writhe,
                                        center_1, center_2, density and each with _target
    tangles/<r1|r2>/paths               Tensor (P1, P2) per frame: path-pair writhes
    tangles/<r1|r2>/segments            Tensor (E1, E2) per frame: segment GLI matrix
    world/disturbances/<k>              Arrows3D while disturbance k pushes: from the body's
                                        CoM along the force, 1 cm per N (cleared after)
    timing/<name>                       Scalars: FrameRecord.scalars["timing_ms/<name>"]
    metrics/<name>                      Scalars: every other FrameRecord.scalars entry

Timelines: ``sim_time`` (duration, simulated seconds) and ``frame`` (sequence, the
control-frame index). NaN scalars (a value undefined in that frame, or a name missing
from a frame that another frame of the same flush has) are logged as NaN: a gap in the
plot, and every scalar entity has one row per logged frame.

Frames are buffered in preallocated arrays and sent every ``flush_every`` frames and at
:meth:`RerunRecorder.close` with ``send_columns`` (one chunk per entity and flush), so a
frame costs a few array copies. Tensors are stored as float32 (display data: the exact
coordinates are the float64 scalars); each frame's writhe and desired matrices share a
symmetric ``value_range`` so that their colours compare.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
import trimesh

from topo_nao.observation import FrameRecord, SceneInfo

__all__ = ["COORDINATE_NAMES", "RerunRecorder", "build_blueprint", "entity_path"]

COORDINATE_NAMES: tuple[str, ...] = (
    "writhe", "writhe_target",
    "center_1", "center_1_target",
    "center_2", "center_2_target",
    "density", "density_target",
)  # fmt: skip
"""Scalar entities under ``topology/<pair>/``, in the column order of the pair buffer."""

_TIMING_PREFIX = "timing_ms/"
_TENSOR_COLORMAP = rr.components.Colormap.CyanToYellow  # diverging: 0 is dark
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
_PUSH_M_PER_N = 0.01  # drawn arrow length per newton [m/N]
_PUSH_COLOR = (230, 40, 40)


def entity_path(*parts: str) -> str:
    """Join entity path parts, escaping each one (``"a|b"`` stays one part)."""
    return "/".join(rr.escape_entity_path_part(str(p)) for p in parts)


def _scalar_entity(name: str) -> str:
    """Entity of a FrameRecord scalar: ``timing_ms/x`` → ``timing/x``, else ``metrics/<name>``."""
    if name.startswith(_TIMING_PREFIX):
        return entity_path("timing", *name[len(_TIMING_PREFIX):].split("/"))
    return entity_path("metrics", *name.split("/"))


def _robot_pairs(robots: Sequence[str]) -> list[str]:
    """Keys of FrameRecord.tangles / segment_writhe: ``"a|b"`` for every robot pair, in order."""
    return [f"{r1}|{r2}" for r1, r2 in itertools.combinations(robots, 2)]


# --------------------------------------------------------------------------------------
# blueprint
# --------------------------------------------------------------------------------------


def _tensor_view(name: str, origin: str) -> rrb.TensorView:
    return rrb.TensorView(
        name=name,
        origin=origin,
        scalar_mapping=rrb.TensorScalarMapping(colormap=_TENSOR_COLORMAP),
        view_fit=rrb.components.ViewFit.FillKeepAspectRatio,
    )


def build_blueprint(scene: SceneInfo) -> rrb.Blueprint:
    """Default blueprint, one expression: on the left the 3D scene over tabs of metrics and
    timings; on the right one row per pair (writhe, center and density, actual vs target,
    stacked, beside the heat maps of T and T_d, which share a symmetric value range per
    frame) and a last row of tabs with each robot pair's path and segment tangle matrices."""
    pairs = [(p.name, entity_path("topology", p.name)) for p in scene.pairs]
    tangles = [(key, entity_path("tangles", key)) for key in _robot_pairs(scene.robots)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="world"),
                rrb.Tabs(
                    rrb.TimeSeriesView(name="metrics", origin="metrics"),
                    rrb.TimeSeriesView(name="timing [ms]", origin="timing"),
                ),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                *(
                    rrb.Horizontal(
                        rrb.Vertical(
                            rrb.TimeSeriesView(
                                name=f"{name}: writhe", origin=origin,
                                contents=["$origin/writhe", "$origin/writhe_target"],
                            ),
                            rrb.TimeSeriesView(
                                name=f"{name}: center", origin=origin,
                                contents=[f"$origin/{c}" for c in COORDINATE_NAMES if c.startswith("center")],
                            ),
                            rrb.TimeSeriesView(
                                name=f"{name}: density [rad]", origin=origin,
                                contents=["$origin/density", "$origin/density_target"],
                            ),
                        ),
                        _tensor_view(f"{name}: T", f"{origin}/writhe_matrix"),
                        _tensor_view(f"{name}: T_d", f"{origin}/desired_matrix"),
                        column_shares=[2, 1, 1],
                    )
                    for name, origin in pairs
                ),
                rrb.Tabs(
                    *(
                        _tensor_view(f"{key}: {what}", f"{origin}/{what}")
                        for key, origin in tangles
                        for what in ("paths", "segments")
                    )
                ),
            ),
            column_shares=[2, 3],
        ),
        collapse_panels=False,
    )


# --------------------------------------------------------------------------------------
# static geometry
# --------------------------------------------------------------------------------------


def _geom_mesh(model: mujoco.MjModel, geom: int) -> trimesh.Trimesh | None:
    """Display mesh of one geom in its own frame, or None for types not drawn (planes,
    height fields, SDFs)."""
    kind = model.geom_type[geom]
    size = model.geom_size[geom]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=size[0])
    if kind == G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=1.0)
        mesh.apply_scale(size[:3])
        return mesh
    if kind == G.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=_CAPSULE_COUNT)
    if kind == G.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_CYLINDER_SECTIONS)
        mesh.unmerge_vertices()  # flat caps: one normal per face corner
        return mesh
    if kind == G.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2.0 * size[:3])
        mesh.unmerge_vertices()
        return mesh
    if kind == G.mjGEOM_MESH:
        mesh_id = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
        f0, nf = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf], process=False)
    return None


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


# --------------------------------------------------------------------------------------
# arrow columns that the SDK's converters do not batch (or batch slowly)
# --------------------------------------------------------------------------------------


class _ArrowBatch:
    """A ready pyarrow array as a ComponentBatchLike (for rr.ComponentColumn)."""

    def __init__(self, array: pa.Array):
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


class _ColumnFactory:
    """Builds Tensor and LineStrips3D columns of many rows directly in arrow (poses go
    through the SDK's public ``rr.Transform3D.columns``).

    ``rr.Tensor.columns`` refuses a batch of tensors ("Tensors do not support batches") and
    ``rr.LineStrips3D.columns`` converts strip by strip (~0.6 µs per strip); both arrow
    layouts are taken from one row built by the SDK itself (its public ``columns`` and
    ``ComponentColumn`` API), so they match this version.
    """

    def __init__(self) -> None:
        (tensor_column,) = (
            c for c in rr.Tensor.columns(data=np.zeros((1, 1), np.float32))
            if c.component_descriptor().component.endswith(":data")
        )
        self._tensor = tensor_column.component_descriptor()
        tensor_type = tensor_column.as_arrow_array().type.value_type
        self._tensor_fields = list(tensor_type)
        self._shape_type = tensor_type.field("shape").type
        self._names_type = tensor_type.field("names").type
        self._buffer_type = tensor_type.field("buffer").type
        self._f32 = [f.name for f in self._buffer_type].index("F32")
        self._f32_code = self._buffer_type.type_codes[self._f32]
        (range_column,) = (
            c for c in rr.Tensor.columns(value_range=[[0.0, 1.0]])
            if c.component_descriptor().component.endswith(":value_range")
        )
        self._range = range_column.component_descriptor()
        (strips_column,) = rr.LineStrips3D.columns(strips=[np.zeros((2, 3))])
        self._strips = strips_column.component_descriptor()
        self._strip_type = strips_column.as_arrow_array().type.value_type

    def tensors(self, matrices: np.ndarray) -> rr.ComponentColumn:
        """One tensor per row of ``matrices`` (n, r, c), stored as float32."""
        n, rows, cols = matrices.shape
        size = rows * cols
        shape = pa.ListArray.from_arrays(
            pa.array(np.arange(0, 2 * n + 1, 2, dtype=np.int32)),
            pa.array(np.tile(np.array([rows, cols], dtype=np.uint64), n)),
        ).cast(self._shape_type)
        values = pa.ListArray.from_arrays(
            pa.array(np.arange(0, size * n + 1, size, dtype=np.int32)),
            # a copy: arrow wraps numpy memory and the SDK encodes it later, on its thread
            pa.array(matrices.astype(np.float32).ravel()),
        ).cast(self._buffer_type[self._f32].type)
        children = [pa.nulls(0, type=f.type) for f in self._buffer_type]
        children[self._f32] = values
        buffer = pa.Array.from_buffers(
            type=self._buffer_type,
            length=n,
            buffers=[
                None,
                pa.py_buffer(np.full(n, self._f32_code, dtype=np.int8)),
                pa.py_buffer(np.arange(n, dtype=np.int32)),
            ],
            children=children,
        )
        data = pa.StructArray.from_arrays(
            [shape, pa.nulls(n, type=self._names_type), buffer], fields=self._tensor_fields
        )
        return rr.ComponentColumn(self._tensor, _ArrowBatch(data))

    def value_ranges(self, ranges: np.ndarray) -> rr.ComponentColumn:
        """One Range1D (min, max) per row of ``ranges`` (n, 2)."""
        return rr.ComponentColumn(self._range, rr.components.ValueRangeBatch(ranges))

    @staticmethod
    def poses(translations: np.ndarray, quaternions: np.ndarray) -> rr.ComponentColumnList:
        """Transform3D translation and quaternion columns, one pose per row (the SDK's own
        batch conversion: ``rr.Transform3D.columns``).

        Args:
            translations: shape (n, 3) [m]. quaternions: shape (n, 4), **xyzw** (Rerun order).
        """
        return rr.Transform3D.columns(translation=translations, quaternion=quaternions)

    def strips(self, segments: np.ndarray) -> rr.ComponentColumn:
        """Line strips of two points per segment; ``segments`` (n, E, 2, 3): E strips a row."""
        n, n_edges = segments.shape[:2]
        flat = pa.array(segments.astype(np.float32).ravel())  # a copy (see tensors)
        points = pa.FixedSizeListArray.from_arrays(flat, 3)
        strips = pa.ListArray.from_arrays(
            pa.array(np.arange(0, 2 * n * n_edges + 1, 2, dtype=np.int32)), points
        ).cast(self._strip_type)
        return rr.ComponentColumn(self._strips, _ArrowBatch(strips), lengths=np.full(n, n_edges))


# --------------------------------------------------------------------------------------
# the recorder
# --------------------------------------------------------------------------------------


class RerunRecorder:
    """Writes a run to a Rerun ``.rrd`` file (see the module docstring for what and where).

    Args:
        path: the ``.rrd`` file to write (its folder must exist).
        application_id: Rerun application id (the viewer keeps one blueprint per id).
        recording_id: Rerun recording id; None: a random one.
        flush_every: frames buffered before they are sent to the file (≥ 1).

    The file is opened by :meth:`start` (``rec.save`` with the default blueprint of the
    scene) and completed by :meth:`close`, which sends what is buffered and writes the
    footer; call it in a ``finally`` (or use the recorder as a context manager) so that an
    interrupted run keeps everything logged so far. Frames flushed before a crash that
    skips :meth:`close` stay readable too (the file then lacks its footer).
    """

    def __init__(
        self,
        path: Path,
        *,
        application_id: str = "topo-nao",
        recording_id: str | None = None,
        flush_every: int = 200,
    ):
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be >= 1 frames, got {flush_every!r}")
        self.path = Path(path)
        self.flush_every = int(flush_every)
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self._started = False
        self._closed = False
        self._scene: SceneInfo | None = None
        self._columns = _ColumnFactory()
        self._count = 0
        self._allocated = False
        self._pushing: set[int] = set()

    # -- Recorder protocol -------------------------------------------------------------

    def start(self, scene: SceneInfo) -> None:
        """Open the file with the scene's default blueprint and log the static geometry."""
        if self._started:
            raise RuntimeError("RerunRecorder.start() was already called")
        if self._closed:
            raise RuntimeError("RerunRecorder.start() after close()")
        self._scene = scene
        self._rec.save(self.path, default_blueprint=build_blueprint(scene))
        self._started = True
        model = scene.model
        self._bodies: list[tuple[str, int]] = []  # (entity, body id) of every robot body
        self._robot_index = {robot: k for k, robot in enumerate(scene.robots)}
        for body in range(1, model.nbody):
            robot, rest = self._owner(model.body(body).name)
            if robot is not None:
                self._bodies.append((entity_path("world", robot, rest), body))
        self._pair_index = {p.name: k for k, p in enumerate(scene.pairs)}
        self._log_static_world(model)
        self._log_static_geoms(model)
        self._log_static_styles(scene)

    def log_frame(self, frame: FrameRecord) -> None:
        """Copy the frame into the buffers; send them when ``flush_every`` frames are in."""
        if not self._started or self._closed:
            raise RuntimeError("RerunRecorder.log_frame() needs start() first and no close()")
        if not self._allocated:
            self._allocate(frame)
        k = self._count
        self._time[k] = frame.time
        self._frame[k] = frame.frame
        self._xpos[k] = frame.body_xpos
        self._xquat[k] = frame.body_xquat
        self._skeleton[k] = frame.skeleton_points
        coords = self._coords
        for pair in frame.pairs:
            i = self._pair_index[pair.name]
            self._writhe[i][k] = pair.writhe_matrix
            self._desired[i][k] = pair.desired_matrix
            a, t = pair.actual, pair.target
            coords[k, i] = (
                a.writhe, t.writhe, a.center[0], t.center[0],
                a.center[1], t.center[1], a.density, t.density,
            )  # fmt: skip
        for store, source in ((self._tangles, frame.tangles), (self._segments, frame.segment_writhe)):
            for key, matrix in source.items():
                buffer = store.get(key)
                if buffer is None:
                    buffer = store[key] = self._new_matrix_buffer(matrix)
                buffer[0][k] = matrix
                buffer[1][k] = True
        scalars = self._scalars
        for name, value in frame.scalars.items():
            column = scalars.get(name)
            if column is None:
                column = scalars[name] = np.full(self.flush_every, np.nan)
            column[k] = value
        self._count = k + 1
        if frame.disturbances:
            self._log_disturbances(frame)
        if self._count == self.flush_every:
            self.flush()

    def _log_disturbances(self, frame: FrameRecord) -> None:
        """Arrows of the active pushes (rare: logged directly, not buffered); an arrow is
        cleared in the first frame its push is off."""
        rec = self._rec
        for k, body, origin, force in frame.disturbances:
            active = bool(np.any(force))
            if not active and k not in self._pushing:
                continue
            rec.set_time("sim_time", duration=frame.time)
            rec.set_time("frame", sequence=frame.frame)
            entity = entity_path("world", "disturbances", str(k))
            if active:
                rec.log(entity, rr.Arrows3D(origins=[origin], vectors=[np.asarray(force) * _PUSH_M_PER_N],
                                            colors=[_PUSH_COLOR], radii=[0.004],
                                            labels=[f"{body}: {np.linalg.norm(force):.1f} N"]))
                self._pushing.add(k)
            else:
                rec.log(entity, rr.Clear(recursive=False))
                self._pushing.discard(k)

    def close(self) -> None:
        """Send what is buffered, write the file's footer and close it. Idempotent."""
        if self._closed:
            return
        try:
            if not self._started:
                self._rec.save(self.path)  # never started: still leave a valid (empty) file
            else:
                self.flush()
            self._rec.flush()
        finally:
            self._closed = True
            self._rec.disconnect()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- buffers -----------------------------------------------------------------------

    def _owner(self, name: str) -> tuple[str | None, str]:
        """(robot, name without its prefix) of a body/geom name, (None, name) if no robot's."""
        robot, sep, rest = name.partition("/")
        if sep and robot in self._robot_index and rest:
            return robot, rest
        return None, name

    def _allocate(self, frame: FrameRecord) -> None:
        n = self.flush_every
        self._time = np.zeros(n)
        self._frame = np.zeros(n, dtype=np.int64)
        self._xpos = np.zeros((n, *np.shape(frame.body_xpos)))
        self._xquat = np.zeros((n, *np.shape(frame.body_xquat)))
        self._skeleton = np.zeros((n, *np.shape(frame.skeleton_points)))
        pairs = {p.name: p for p in frame.pairs}
        self._writhe, self._desired = [], []
        for info in self._scene.pairs:
            shape = np.shape(pairs[info.name].writhe_matrix) if info.name in pairs else (1, 1)
            self._writhe.append(np.full((n, *shape), np.nan, dtype=np.float32))
            self._desired.append(np.full((n, *shape), np.nan, dtype=np.float32))
        self._coords = np.full((n, len(self._scene.pairs), len(COORDINATE_NAMES)), np.nan)
        self._tangles: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._segments: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._scalars: dict[str, np.ndarray] = {}
        self._allocated = True

    def _new_matrix_buffer(self, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (flush_every, r, c) float32, present (flush_every,) bool) for one key."""
        n = self.flush_every
        return np.zeros((n, *np.shape(matrix)), dtype=np.float32), np.zeros(n, dtype=bool)

    def _reset_window(self) -> None:
        self._count = 0
        self._coords.fill(np.nan)
        for i in range(len(self._writhe)):
            self._writhe[i].fill(np.nan)
            self._desired[i].fill(np.nan)
        for store in (self._tangles, self._segments):
            for _, present in store.values():
                present.fill(False)
        for column in self._scalars.values():
            column.fill(np.nan)

    # -- sending -----------------------------------------------------------------------

    def flush(self) -> None:
        """Send the buffered frames (one ``send_columns`` chunk per entity).

        The columns are built first (no side effect: an interrupt there leaves the window
        to close()), then the window is emptied, then they are sent; an interrupt during
        the sending loses the rest of that window rather than sending rows twice. Every
        array handed to the SDK is a fresh copy: arrow wraps numpy memory without copying
        and the SDK encodes it later on its own thread, after the buffers are reused.
        """
        n = self._count
        if n == 0:
            return
        sends = self._columns_of_window(n)
        self._reset_window()
        rec = self._rec
        for entity, indexes, columns in sends:
            rr.send_columns(entity, indexes, columns, recording=rec)

    def _columns_of_window(self, n: int) -> list[tuple[str, list, list]]:
        scene = self._scene
        times = [
            rr.TimeColumn("sim_time", duration=self._time[:n].copy()),
            rr.TimeColumn("frame", sequence=self._frame[:n].copy()),
        ]
        sends: list[tuple[str, list, list]] = []
        bodies = [body for _, body in self._bodies]
        # (nbody, n, k) float32 copies, body-major so that each body's rows are contiguous
        xpos = np.ascontiguousarray(self._xpos[:n, bodies].transpose(1, 0, 2), dtype=np.float32)
        xquat = np.ascontiguousarray(
            self._xquat[:n, bodies][:, :, [1, 2, 3, 0]].transpose(1, 0, 2), dtype=np.float32
        )  # wxyz (MuJoCo) → xyzw (Rerun)
        for k, (entity, _) in enumerate(self._bodies):
            sends.append((entity, times, self._columns.poses(xpos[k], xquat[k])))
        for robot in scene.robots:
            start, _ = scene.skeleton_slices[robot]
            edges = np.asarray(scene.skeleton_edges[robot], dtype=np.int64) + start
            if len(edges) == 0:
                continue
            segments = self._skeleton[:n][:, edges]  # (n, E, 2, 3)
            sends.append((entity_path("world", robot, "skeleton"), times, [self._columns.strips(segments)]))
        for i, info in enumerate(scene.pairs):
            base = ("topology", info.name)
            writhe, desired = self._writhe[i][:n], self._desired[i][:n]
            bound = np.maximum(
                np.nanmax(np.abs(writhe), axis=(1, 2), initial=0.0),
                np.nanmax(np.abs(desired), axis=(1, 2), initial=0.0),
            )
            bound = np.where(np.isfinite(bound) & (bound > 1e-6), bound, 1e-6)
            ranges = self._columns.value_ranges(np.stack([-bound, bound], axis=1))
            for what, matrices in (("writhe_matrix", writhe), ("desired_matrix", desired)):
                sends.append((entity_path(*base, what), times, [self._columns.tensors(matrices), ranges]))
            for c, coordinate in enumerate(COORDINATE_NAMES):
                sends.append((entity_path(*base, coordinate), times,
                              rr.Scalars.columns(scalars=self._coords[:n, i, c].copy())))  # fmt: skip
        for what, store in (("paths", self._tangles), ("segments", self._segments)):
            for key, (values, present) in store.items():
                rows = np.flatnonzero(present[:n])
                if len(rows) == 0:
                    continue
                sub_times = times if len(rows) == n else [
                    rr.TimeColumn("sim_time", duration=self._time[rows]),
                    rr.TimeColumn("frame", sequence=self._frame[rows]),
                ]
                tensors = self._columns.tensors(values[rows])
                sends.append((entity_path("tangles", key, what), sub_times, [tensors]))
        for name, column in self._scalars.items():
            sends.append((_scalar_entity(name), times, rr.Scalars.columns(scalars=column[:n].copy())))
        return sends

    # -- static ------------------------------------------------------------------------

    def _log_static_world(self, model: mujoco.MjModel) -> None:
        rec = self._rec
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

    def _log_static_geoms(self, model: mujoco.MjModel) -> None:
        """One static Mesh3D per visible robot geom, in its body's frame."""
        self.geom_entities: list[str] = []
        body_entity = {body: entity for entity, body in self._bodies}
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
            _, rest = self._owner(name)
            part = rest if name else f"geom_{geom}"
            entity = body_entity[body] + "/" + rr.escape_entity_path_part(part)
            mesh3d = _mesh3d(mesh, model.geom_pos[geom], model.geom_quat[geom], rgba)
            self._rec.log(entity, mesh3d, static=True)
            self.geom_entities.append(entity)

    def _log_static_styles(self, scene: SceneInfo) -> None:
        """Skeleton colours and widths per robot; series names and colours per pair."""
        rec = self._rec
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

