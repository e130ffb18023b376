"""Rerun recording of a run: the only package of topo-nao that imports rerun.

:class:`RerunRecorder` implements :class:`topo_nao.observe.records.Recorder`. It writes one
``.rrd`` file (streamed while the run goes on) with a default blueprint.

Entity paths (each part escaped with ``rr.escape_entity_path_part``, so a pair named
``hold`` gives ``topology/hold/writhe`` and the robot pair ``a-b`` gives ``tangles/a-b``)::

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
    tangles/<r1-r2>/paths               Tensor (P1, P2) per frame: path-pair writhes
    tangles/<r1-r2>/segments            Tensor (E1, E2) per frame: segment GLI matrix
    world/disturbances/<k>              Arrows3D while disturbance k pushes: from the body's
                                        CoM along the force, 1 cm per N (cleared after)
    timing/<name>                       Scalars: FrameRecord.scalars["timing_ms/<name>"]
    metrics/<name>                      Scalars: every other FrameRecord.scalars entry

Timelines: ``sim_time`` (duration, simulated seconds) and ``frame`` (sequence, the
control-frame index). NaN scalars (a value undefined in that frame, or a name missing
from a frame that another frame of the same flush has) are logged as NaN: a gap in the
plot, and every scalar entity has one row per logged frame.

Frames are buffered in preallocated arrays and sent ``flush_every`` at a time (a window
waits for ``flush_every // 8`` more frames, so that a run's last few go with it) and at
:meth:`RerunRecorder.close` with ``send_columns``, one chunk per entity and flush (the SDK's
file writer encodes them on its own thread: ``close(wait=False)`` returns once they are
sent, and a run waits for the writer only after writing its results): poses,
skeletons and scalars through the SDK's ``columns``, tensors as one arrow column in the
SDK's own layout (``columns.TensorColumn``: the SDK converts tensors only one by one, at
~0.3–0.9 ms each). Tensors are stored as
float32 (display data: the exact coordinates are the float64 scalars); each frame's writhe
and desired matrices share a symmetric ``value_range`` so that their colours compare.

Modules: ``paths`` (entity paths, the coordinate names), ``blueprint`` (the default
layout), ``geometry`` (the static world: floor, geom meshes, styles), ``columns`` (a
window of buffered frames → what is sent), ``recorder`` (:class:`RerunRecorder`).
"""

from topo_nao.recording.blueprint import build_blueprint
from topo_nao.recording.paths import COORDINATE_NAMES, entity_path
from topo_nao.recording.recorder import RerunRecorder

__all__ = ["COORDINATE_NAMES", "RerunRecorder", "build_blueprint", "entity_path"]
