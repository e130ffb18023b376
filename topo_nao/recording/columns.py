"""A window of buffered frames and what it sends: poses, skeletons and scalars as columns
(``rr.send_columns``), tensors row by row (``rec.log``), all through Rerun's public API.

Rerun's Python SDK builds no column of several tensors (``rr.Tensor.columns`` takes one
tensor; a ``TensorDataBatch`` of several fails, rerun-io/rerun#8361), so each tensor row is
its own ``rr.Tensor`` logged at its frame's time; the SDK's batcher groups the rows into
chunks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from topo_nao.observation import FrameRecord, SceneInfo
from topo_nao.recording.paths import COORDINATE_NAMES, entity_path, scalar_entity


@dataclass(frozen=True, slots=True)
class ColumnSend:
    """One ``send_columns`` chunk: ``columns`` of an entity at the rows of ``indexes``."""

    entity: str
    indexes: list
    columns: list

    def send(self, rec: rr.RecordingStream) -> None:
        rr.send_columns(self.entity, self.indexes, self.columns, recording=rec)


@dataclass(frozen=True, slots=True)
class TensorRows:
    """Tensors of one entity, one per row, logged at each row's time.

    Attributes:
        entity: the entity path.
        times: shape (n,), simulated time of each row [s].
        frames: shape (n,), control-frame index of each row.
        tensors: n ``rr.Tensor`` archetypes (float32 copies, own memory).
    """

    entity: str
    times: np.ndarray
    frames: np.ndarray
    tensors: list

    def send(self, rec: rr.RecordingStream) -> None:
        for time, frame, tensor in zip(self.times.tolist(), self.frames.tolist(), self.tensors):
            rec.set_time("sim_time", duration=time)
            rec.set_time("frame", sequence=frame)
            rec.log(self.entity, tensor)


Send = ColumnSend | TensorRows


def _tensors(matrices: np.ndarray, ranges: np.ndarray | None = None) -> list:
    """``rr.Tensor`` of each row of ``matrices`` (n, r, c) as float32, with the row's
    ``value_range`` (n, 2) when given. Fresh copies: the SDK encodes on its own thread,
    after the buffers are reused."""
    values = np.array(matrices, dtype=np.float32)  # a copy
    if ranges is None:
        return [rr.Tensor(v) for v in values]
    return [rr.Tensor(v, value_range=(float(lo), float(hi))) for v, (lo, hi) in zip(values, ranges)]


def _strips(segments: np.ndarray) -> rr.ComponentColumnList:
    """Line strips of two points per segment; ``segments`` (n, E, 2, 3): E strips a row."""
    n, n_edges = segments.shape[:2]
    points = np.array(segments, dtype=np.float32).reshape(n * n_edges, 2, 3)  # a copy
    return rr.LineStrips3D.columns(strips=points).partition(np.full(n, n_edges))


def _symmetric_ranges(writhe: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """(n, 2) ranges [−b, b] per row, b the largest |entry| of both matrices (≥ 1e-6)."""
    bound = np.maximum(
        np.nanmax(np.abs(writhe), axis=(1, 2), initial=0.0),
        np.nanmax(np.abs(desired), axis=(1, 2), initial=0.0),
    )
    bound = np.where(np.isfinite(bound) & (bound > 1e-6), bound, 1e-6)
    return np.stack([-bound, bound], axis=1)


class FrameWindow:
    """Preallocated buffers for ``size`` frames (shapes from the first frame) and the sends
    that empty them.

    Args:
        scene: the recorded scene (robots, pairs, skeleton edges).
        bodies: (entity, body id) of every robot body, in sending order.
        first: the first frame (buffer shapes).
        size: frames per window (the recorder's ``flush_every``).
    """

    def __init__(self, scene: SceneInfo, bodies: Sequence[tuple[str, int]], first: FrameRecord, size: int):
        self.scene = scene
        self.bodies = list(bodies)
        self.size = size
        self.count = 0
        self._pair_index = {p.name: k for k, p in enumerate(scene.pairs)}
        self._time = np.zeros(size)
        self._frame = np.zeros(size, dtype=np.int64)
        self._xpos = np.zeros((size, *np.shape(first.body_xpos)))
        self._xquat = np.zeros((size, *np.shape(first.body_xquat)))
        self._skeleton = np.zeros((size, *np.shape(first.skeleton_points)))
        pairs = {p.name: p for p in first.pairs}
        self._writhe, self._desired = [], []
        for info in scene.pairs:
            shape = np.shape(pairs[info.name].writhe_matrix) if info.name in pairs else (1, 1)
            self._writhe.append(np.full((size, *shape), np.nan, dtype=np.float32))
            self._desired.append(np.full((size, *shape), np.nan, dtype=np.float32))
        self._coords = np.full((size, len(scene.pairs), len(COORDINATE_NAMES)), np.nan)
        self._tangles: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._segments: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._scalars: dict[str, np.ndarray] = {}

    @property
    def full(self) -> bool:
        return self.count == self.size

    def add(self, frame: FrameRecord) -> None:
        """Copy one frame into the next row (the window must not be full)."""
        k = self.count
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
                column = scalars[name] = np.full(self.size, np.nan)
            column[k] = value
        self.count = k + 1

    def _new_matrix_buffer(self, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (size, r, c) float32, present (size,) bool) for one key."""
        return np.zeros((self.size, *np.shape(matrix)), dtype=np.float32), np.zeros(self.size, dtype=bool)

    def reset(self) -> None:
        """Empty the window (the buffers stay allocated)."""
        self.count = 0
        self._coords.fill(np.nan)
        for i in range(len(self._writhe)):
            self._writhe[i].fill(np.nan)
            self._desired[i].fill(np.nan)
        for store in (self._tangles, self._segments):
            for _, present in store.values():
                present.fill(False)
        for column in self._scalars.values():
            column.fill(np.nan)

    def sends(self) -> list[Send]:
        """What the buffered rows send, built without side effects: one :class:`ColumnSend`
        per entity with columns, one :class:`TensorRows` per tensor entity. Every array in
        them is a fresh copy."""
        n = self.count
        scene = self.scene
        time, frame = self._time[:n].copy(), self._frame[:n].copy()
        times = [rr.TimeColumn("sim_time", duration=time), rr.TimeColumn("frame", sequence=frame)]
        sends: list[Send] = []
        bodies = [body for _, body in self.bodies]
        # (nbody, n, k) float32 copies, body-major so that each body's rows are contiguous
        xpos = np.ascontiguousarray(self._xpos[:n, bodies].transpose(1, 0, 2), dtype=np.float32)
        xquat = np.ascontiguousarray(
            self._xquat[:n, bodies][:, :, [1, 2, 3, 0]].transpose(1, 0, 2), dtype=np.float32
        )  # wxyz (MuJoCo) → xyzw (Rerun)
        for k, (entity, _) in enumerate(self.bodies):
            sends.append(ColumnSend(entity, times, rr.Transform3D.columns(translation=xpos[k], quaternion=xquat[k])))
        for robot in scene.robots:
            start, _ = scene.skeleton_slices[robot]
            edges = np.asarray(scene.skeleton_edges[robot], dtype=np.int64) + start
            if len(edges) == 0:
                continue
            segments = self._skeleton[:n][:, edges]  # (n, E, 2, 3)
            sends.append(ColumnSend(entity_path("world", robot, "skeleton"), times, _strips(segments)))
        for i, info in enumerate(scene.pairs):
            base = ("topology", info.name)
            writhe, desired = self._writhe[i][:n], self._desired[i][:n]
            ranges = _symmetric_ranges(writhe, desired)
            for what, matrices in (("writhe_matrix", writhe), ("desired_matrix", desired)):
                sends.append(TensorRows(entity_path(*base, what), time, frame, _tensors(matrices, ranges)))
            for c, coordinate in enumerate(COORDINATE_NAMES):
                sends.append(ColumnSend(entity_path(*base, coordinate), times,
                                        rr.Scalars.columns(scalars=self._coords[:n, i, c].copy())))  # fmt: skip
        for what, store in (("paths", self._tangles), ("segments", self._segments)):
            for key, (values, present) in store.items():
                rows = np.flatnonzero(present[:n])
                if len(rows) == 0:
                    continue
                sends.append(TensorRows(entity_path("tangles", key, what), time[rows], frame[rows],
                                        _tensors(values[rows])))
        for name, column in self._scalars.items():
            sends.append(ColumnSend(scalar_entity(name), times, rr.Scalars.columns(scalars=column[:n].copy())))
        return sends
