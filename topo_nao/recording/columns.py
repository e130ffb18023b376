"""A window of buffered frames and what it sends: poses, skeletons, scalars and tensors as
columns (``rr.send_columns``), one call per entity and window.

Rerun's Python SDK builds no column of several tensors (``rr.Tensor.columns`` takes one
tensor; a ``TensorDataBatch`` of several fails, rerun-io/rerun#8361), and a tensor built row
by row costs ~0.3–0.9 ms in the SDK's converters (four per frame: most of a control frame).
:class:`TensorColumn` therefore assembles the arrow column of many tensors itself, in the
layout it reads off a one-row column built by the SDK (``rr.Tensor.columns``), and hands it
to the public ``rr.ComponentColumn``; ``tests/recording/test_recording.py`` checks its rows equal the
SDK's own encoding of each tensor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr

from topo_nao.observe.records import FrameRecord, SceneInfo
from topo_nao.recording.paths import COORDINATE_NAMES, entity_path, scalar_entity


def sim_time_ns(seconds) -> np.ndarray:
    """Times [s] as whole nanoseconds (timedelta64[ns]) for Rerun's ``sim_time`` timeline,
    rounded: Rerun truncates float seconds, so 4.1 s (0.02 × 205) was logged at 4.099999999 s."""
    return np.round(np.asarray(seconds, dtype=float) * 1e9).astype("timedelta64[ns]")


@dataclass(frozen=True, slots=True)
class ColumnSend:
    """One ``send_columns`` chunk: ``columns`` of an entity at the rows of ``indexes``."""

    entity: str
    indexes: list
    columns: list

    def send(self, rec: rr.RecordingStream) -> None:
        rr.send_columns(self.entity, self.indexes, self.columns, recording=rec)


class _ArrowBatch:
    """A ready arrow array as a ``ComponentBatchLike`` (what ``rr.ComponentColumn`` takes)."""

    def __init__(self, array: pa.Array):
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


class TensorColumn:
    """Columns of many float32 tensors (and value ranges) for ``rr.send_columns``.

    The arrow types and component descriptors are read once off a one-row column that the
    SDK builds itself (``rr.Tensor.columns``), so they follow the installed Rerun version.
    """

    def __init__(self) -> None:
        try:  # the SDK's own arrow type of a tensor and its components' descriptors
            from rerun.encodings.tensor_data import TensorDataBatch  # noqa: PLC0415

            tensor_type = TensorDataBatch._ARROW_DATATYPE  # noqa: SLF001
            self._data, self._range = rr.Tensor.descriptor_data(), rr.Tensor.descriptor_value_range()
        except (ImportError, AttributeError):  # read off a one-row column the SDK builds (imports pyarrow.compute, ~0.15 s)
            columns = {c.component_descriptor().component: c
                       for c in rr.Tensor.columns(data=np.zeros((1, 1), np.float32), value_range=[[0.0, 1.0]])}
            data, value_range = columns["Tensor:data"], columns["Tensor:value_range"]
            self._data = data.component_descriptor()
            self._range = value_range.component_descriptor()
            tensor_type = data.as_arrow_array().type.value_type
        self._fields = list(tensor_type)
        self._shape_type = tensor_type.field("shape").type
        self._names_type = tensor_type.field("names").type
        self._buffer_type = tensor_type.field("buffer").type
        self._f32 = [f.name for f in self._buffer_type].index("F32")
        self._f32_code = self._buffer_type.type_codes[self._f32]

    def tensors(self, matrices: np.ndarray) -> rr.ComponentColumn:
        """One tensor per row of ``matrices`` (n, r, c), stored as float32 (a copy: the SDK
        encodes on its own thread, after the window's buffers are reused). The arrays are
        built in their final types (no ``cast``: that would import ``pyarrow.compute``)."""
        n, rows, cols = matrices.shape
        size = rows * cols
        shape = pa.ListArray.from_arrays(
            pa.array(np.arange(0, 2 * n + 1, 2, dtype=np.int32)),
            pa.array(np.tile(np.array([rows, cols], dtype=np.uint64), n)), type=self._shape_type,
        )
        values = pa.ListArray.from_arrays(
            pa.array(np.arange(0, size * n + 1, size, dtype=np.int32)),
            pa.array(np.array(matrices, dtype=np.float32).ravel()), type=self._buffer_type[self._f32].type,
        )
        children = [pa.nulls(0, type=f.type) for f in self._buffer_type]
        children[self._f32] = values
        buffer = pa.Array.from_buffers(
            type=self._buffer_type, length=n, children=children,
            buffers=[None, pa.py_buffer(np.full(n, self._f32_code, dtype=np.int8)),
                     pa.py_buffer(np.arange(n, dtype=np.int32))],
        )
        data = pa.StructArray.from_arrays([shape, pa.nulls(n, type=self._names_type), buffer], fields=self._fields)
        return rr.ComponentColumn(self._data, _ArrowBatch(data))

    def value_ranges(self, ranges: np.ndarray) -> rr.ComponentColumn:
        """One (min, max) value range per row of ``ranges`` (n, 2)."""
        return rr.ComponentColumn(self._range, rr.components.ValueRangeBatch(np.asarray(ranges, dtype=np.float64)))


class TransformColumns:
    """Translation and quaternion columns of ``rr.Transform3D`` built straight in their
    arrow types (the SDK's ``Transform3D.columns`` spends ~0.5 ms a call in its converters,
    once per body and window); the SDK's own columns where its types cannot be read."""

    def __init__(self) -> None:
        try:
            from rerun.components import RotationQuatBatch, Translation3DBatch  # noqa: PLC0415

            self._types = (Translation3DBatch._ARROW_DATATYPE, RotationQuatBatch._ARROW_DATATYPE)  # noqa: SLF001
            self._descriptors = (rr.Transform3D.descriptor_translation(), rr.Transform3D.descriptor_quaternion())
        except (ImportError, AttributeError):
            self._types = None

    def columns(self, translation: np.ndarray, quaternion: np.ndarray) -> list:
        """One pose per row: translation (n, 3) [m], quaternion (n, 4) xyzw, float32 (the
        arrays are wrapped, not copied: hand over copies)."""
        return self.bodies(translation[None], quaternion[None])[0]

    def bodies(self, translation: np.ndarray, quaternion: np.ndarray) -> list[list]:
        """:meth:`columns` of many bodies at once: translation (B, n, 3), quaternion (B, n,
        4), C-contiguous float32 (wrapped, not copied): each body's columns are slices of one
        arrow array per component (two arrays built for all bodies, not two per body)."""
        if self._types is None:
            return [rr.Transform3D.columns(translation=t, quaternion=q) for t, q in zip(translation, quaternion)]
        n_bodies, n = translation.shape[:2]
        whole = [pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), type=arrow_type)
                 for arrow_type, values in zip(self._types, (translation, quaternion))]
        return [[rr.ComponentColumn(descriptor, _ArrowBatch(array.slice(k * n, n)))
                 for descriptor, array in zip(self._descriptors, whole)] for k in range(n_bodies)]


class ScalarColumns:
    """Columns of ``rr.Scalars`` and ``rr.LineStrips3D`` built straight in their arrow types
    (the SDK's ``Scalars.columns`` spends ~0.1 ms a call in its converters, once per scalar
    and window, and ``LineStrips3D.columns`` a Python step per strip: 36 a frame); the
    SDK's own columns where its types cannot be read."""

    def __init__(self) -> None:
        try:
            from rerun.components import LineStrip3DBatch, ScalarBatch  # noqa: PLC0415

            self._scalar = (rr.Scalars.descriptor_scalars(), ScalarBatch._ARROW_DATATYPE)  # noqa: SLF001
            strip = LineStrip3DBatch._ARROW_DATATYPE  # noqa: SLF001
            self._strip = (rr.LineStrips3D.descriptor_strips(), strip, strip.value_type)
        except (ImportError, AttributeError):
            self._scalar = self._strip = None

    def scalars(self, values: np.ndarray) -> list:
        """One scalar per row of ``values`` (n,), float64 (wrapped, not copied: hand over a copy)."""
        if self._scalar is None:
            return rr.Scalars.columns(scalars=values)
        descriptor, arrow_type = self._scalar
        return [rr.ComponentColumn(descriptor, _ArrowBatch(pa.array(np.asarray(values, dtype=np.float64),
                                                                    type=arrow_type)))]

    def strips(self, segments: np.ndarray) -> list:
        """Line strips of two points per segment; ``segments`` (n, E, 2, 3): E strips a row
        (stored as float32, a copy)."""
        n, n_edges = segments.shape[:2]
        points = np.array(segments, dtype=np.float32).reshape(n * n_edges, 2, 3)  # a copy
        if self._strip is None:
            return rr.LineStrips3D.columns(strips=points).partition(np.full(n, n_edges))
        descriptor, strip_type, point_type = self._strip
        strips = pa.ListArray.from_arrays(
            pa.array(np.arange(0, 2 * n * n_edges + 1, 2, dtype=np.int32)),
            pa.FixedSizeListArray.from_arrays(pa.array(points.ravel()), type=point_type), type=strip_type,
        )
        return [rr.ComponentColumn(descriptor, _ArrowBatch(strips),
                                   offsets=np.arange(0, n * n_edges + 1, n_edges, dtype=np.int32))]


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
        self._scalar_entities: dict[str, str] = {}
        self._tensor_column = TensorColumn()
        self._transforms = TransformColumns()
        self._columns = ScalarColumns()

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

    def drop(self, k: int) -> None:
        """Drop the first ``k`` rows: the rows after them move to the front (the buffers stay
        allocated; what they leave is emptied as by :meth:`reset`)."""
        n = self.count
        if k >= n:
            self.reset()
            return
        rest = n - k
        buffers = [self._time, self._frame, self._xpos, self._xquat, self._skeleton, self._coords, *self._writhe,
                   *self._desired, *(b for store in (self._tangles, self._segments) for pair in store.values()
                                     for b in pair), *self._scalars.values()]
        for buffer in buffers:
            buffer[:rest] = buffer[k:n]
        self.count = rest
        self._empty(rest, n)

    def reset(self) -> None:
        """Empty the window (the buffers stay allocated)."""
        self.count = 0
        self._empty(0, self.size)

    def _empty(self, start: int, stop: int) -> None:
        """Rows ``start`` … ``stop`` − 1 as an empty window's: NaN values, nothing present."""
        self._coords[start:stop] = np.nan
        for i in range(len(self._writhe)):
            self._writhe[i][start:stop] = np.nan
            self._desired[i][start:stop] = np.nan
        for store in (self._tangles, self._segments):
            for _, present in store.values():
                present[start:stop] = False
        for column in self._scalars.values():
            column[start:stop] = np.nan

    def sends(self, count: int | None = None) -> list[ColumnSend]:
        """What the buffered rows (the first ``count``; default all) send, built without side
        effects: one :class:`ColumnSend` per entity. Every array in them is a fresh copy."""
        n = self.count if count is None else min(count, self.count)
        scene = self.scene
        time, frame = sim_time_ns(self._time[:n]), self._frame[:n].copy()
        times = [rr.TimeColumn("sim_time", duration=time), rr.TimeColumn("frame", sequence=frame)]
        sends: list[ColumnSend] = []
        tensor = self._tensor_column
        bodies = [body for _, body in self.bodies]
        # (nbody, n, k) float32 copies, body-major so that each body's rows are contiguous
        xpos = np.ascontiguousarray(self._xpos[:n, bodies].transpose(1, 0, 2), dtype=np.float32)
        xquat = np.ascontiguousarray(
            self._xquat[:n, bodies][:, :, [1, 2, 3, 0]].transpose(1, 0, 2), dtype=np.float32
        )  # wxyz (MuJoCo) → xyzw (Rerun)
        for (entity, _), columns in zip(self.bodies, self._transforms.bodies(xpos, xquat)):
            sends.append(ColumnSend(entity, times, columns))
        for robot in scene.robots:
            start, _ = scene.skeleton_slices[robot]
            edges = np.asarray(scene.skeleton_edges[robot], dtype=np.int64) + start
            if len(edges) == 0:
                continue
            segments = self._skeleton[:n][:, edges]  # (n, E, 2, 3)
            sends.append(ColumnSend(entity_path("world", robot, "skeleton"), times, self._columns.strips(segments)))
        for i, info in enumerate(scene.pairs):
            base = ("topology", info.name)
            writhe, desired = self._writhe[i][:n], self._desired[i][:n]
            ranges = _symmetric_ranges(writhe, desired)
            for what, matrices in (("writhe_matrix", writhe), ("desired_matrix", desired)):
                sends.append(ColumnSend(entity_path(*base, what), times, [tensor.tensors(matrices),
                                                                          tensor.value_ranges(ranges)]))
            for c, coordinate in enumerate(COORDINATE_NAMES):
                sends.append(ColumnSend(entity_path(*base, coordinate), times,
                                        self._columns.scalars(self._coords[:n, i, c].copy())))  # fmt: skip
        for what, store in (("paths", self._tangles), ("segments", self._segments)):
            for key, (values, present) in store.items():
                rows = np.flatnonzero(present[:n])
                if len(rows) == 0:
                    continue
                indexes = [rr.TimeColumn("sim_time", duration=time[rows]),
                           rr.TimeColumn("frame", sequence=frame[rows])]
                sends.append(ColumnSend(entity_path("tangles", key, what), indexes, [tensor.tensors(values[rows])]))
        entities = self._scalar_entities
        for name, column in self._scalars.items():
            entity = entities.get(name)
            if entity is None:
                entity = entities[name] = scalar_entity(name)
            sends.append(ColumnSend(entity, times, self._columns.scalars(column[:n].copy())))
        return sends
