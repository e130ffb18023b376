"""RerunRecorder: a two-Nao scene recorded to .rrd and read back with rerun.chunk.RrdReader."""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict

import mujoco
import numpy as np
import pytest
import rerun as rr

from topo_nao import topology
from topo_nao.observe.records import FrameRecord, PairFrame, PairInfo, SceneInfo
from topo_nao.recording import COORDINATE_NAMES, RerunRecorder, entity_path
from topo_nao.scenario import RobotConfig
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.robots.skeleton import NAO_TREE

from rerun.chunk import RrdReader


ROBOTS = (RobotConfig("a"), RobotConfig("b", x=0.2, yaw=3.14159))
PAIR = PairInfo("hold", ("a/l_hand-r_hand", "b/l_hand-r_hand"))
N_FRAMES = 50
CONTROL_DT = 0.02  # [s]


def _frames(model: mujoco.MjModel, n_frames: int) -> list[FrameRecord]:
    """Frames of the robots swinging their arms, with the writhe of the real skeletons."""
    qpos0, _ = initial_state(model, ROBOTS, {})
    data = mujoco.MjData(model)
    names = [f"{r.name}/{node}" for r in ROBOTS for node in NAO_TREE.nodes]
    site_ids = np.array([model.site(n).id for n in names])
    n_nodes = len(NAO_TREE.nodes)
    edges = np.array(NAO_TREE.edges)
    path_a, path_b = (NAO_TREE.path(p.split("/")[1]) for p in PAIR.paths)
    arms = [model.joint(f"{r.name}/{side}ShoulderPitch").qposadr[0] for r in ROBOTS for side in "LR"]
    frames = []
    for k in range(n_frames):
        data.qpos[:] = qpos0
        data.qpos[arms] += 0.8 * math.sin(0.2 * k)
        mujoco.mj_forward(model, data)
        points = data.site_xpos[site_ids].copy()
        pa, pb = points[:n_nodes], points[n_nodes:]
        T_all = topology.gli_matrix(pa[edges[:, 0]], pa[edges[:, 1]], pb[edges[:, 0]], pb[edges[:, 1]])
        T = topology.path_writhe_matrix(
            T_all, np.array(path_a.edges), np.array(path_a.signs, float),
            np.array(path_b.edges), np.array(path_b.signs, float),
        )  # fmt: skip
        target = topology.TopologyCoordinates(writhe=0.5 * k / n_frames, center=(0.5, 0.45), density=0.1)
        T_d = topology.desired_writhe_matrix(*T.shape, target.writhe, target.center, target.density)
        tangles = np.array([
            [topology.path_writhe_matrix(
                T_all, np.array(NAO_TREE.path(p).edges), np.array(NAO_TREE.path(p).signs, float),
                np.array(NAO_TREE.path(q).edges), np.array(NAO_TREE.path(q).signs, float)).sum()
             for q in NAO_TREE.path_names]
            for p in NAO_TREE.path_names
        ])  # fmt: skip
        frames.append(FrameRecord(
            frame=k,
            time=k * CONTROL_DT,
            body_xpos=data.xpos.copy(),
            body_xquat=data.xquat.copy(),
            skeleton_points=points,
            pairs=(PairFrame(PAIR.name, topology.topology_coordinates(T), target, T, T_d),),
            tangles={"a-b": tangles},
            segment_writhe={"a-b": T_all},
            scalars={
                "penetration_m": 0.001 * k,
                "zmp_margin_m/a": 0.02,
                "zmp_margin_m/b": math.nan if k % 5 == 0 else 0.03,
                "timing_ms/control": 1.0 + 0.01 * k,
                "timing_ms/qp": 0.4,
            },
            qp_status="solved",
        ))  # fmt: skip
    return frames


@pytest.fixture(scope="module")
def scene() -> SceneInfo:
    model = build_scene(ROBOTS)
    n_nodes = len(NAO_TREE.nodes)
    return SceneInfo(
        scenario="test",
        mode="kinematic",
        model=model,
        robots=("a", "b"),
        skeleton_edges={r.name: np.array(NAO_TREE.edges) for r in ROBOTS},
        skeleton_slices={"a": (0, n_nodes), "b": (n_nodes, 2 * n_nodes)},
        pairs=(PAIR,),
        path_names={r.name: NAO_TREE.path_names for r in ROBOTS},
        control_dt=CONTROL_DT,
    )


@pytest.fixture(scope="module")
def frames(scene) -> list[FrameRecord]:
    return _frames(scene.model, N_FRAMES)


def _read(path) -> dict[str, list]:
    """{entity path: [(is_static, record batch), ...]} of the first recording in the file."""
    chunks = defaultdict(list)
    for chunk in RrdReader(path).stream():
        chunks[chunk.entity_path].append((chunk.is_static, chunk.to_record_batch()))
    return dict(chunks)


def _column(chunks, entity: str, column: str, *, static: bool = False) -> list:
    """One column of an entity, concatenated over its chunks (in file order)."""
    values = []
    for is_static, batch in chunks.get("/" + entity, []):
        if is_static == static and column in batch.schema.names:
            values += batch.column(column).to_pylist()
    return values


def _robot_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0 and model.geom_rgba[g, 3] > 0]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, scene, frames):
    """A recording of all frames, flushed every 16 frames (3 flushes + the close remainder:
    each window waits for 16 // 8 = 2 frames more)."""
    path = tmp_path_factory.mktemp("rec") / "recording.rrd"
    with RerunRecorder(path, recording_id="test", flush_every=16) as recorder:
        recorder.start(scene)
        for frame in frames:
            recorder.log_frame(frame)
    return path, _read(path), recorder


def test_expected_entities_exist(recorded):
    _, chunks, _ = recorded
    expected = [
        "world", "world/floor", "world/a/torso", "world/b/LForeArm", "world/a/skeleton", "world/b/skeleton",
        *(f"topology/hold/{c}" for c in COORDINATE_NAMES),
        "topology/hold/writhe_matrix", "topology/hold/desired_matrix",
        entity_path("tangles", "a-b", "paths"), entity_path("tangles", "a-b", "segments"),
        "timing/control", "timing/qp",
        "metrics/penetration_m", "metrics/zmp_margin_m/a", "metrics/zmp_margin_m/b",
    ]  # fmt: skip
    missing = [e for e in expected if "/" + e not in chunks]
    assert not missing, f"missing entities {missing}; have {sorted(chunks)}"
    assert not any(e.startswith("/metrics/timing") for e in chunks)


def test_one_time_point_per_frame(recorded, frames):
    _, chunks, _ = recorded
    for entity in ("topology/hold/writhe", "timing/control", "metrics/zmp_margin_m/b", "world/a/torso",
                   "world/b/skeleton", "topology/hold/writhe_matrix", entity_path("tangles", "a-b", "paths")):
        assert _column(chunks, entity, "frame") == list(range(N_FRAMES)), entity
    sim_time = _column(chunks, "topology/hold/writhe", "sim_time")
    assert [t.total_seconds() for t in sim_time] == pytest.approx([f.time for f in frames])


@pytest.mark.parametrize("n_frames, windows", [(16, 1), (17, 1), (18, 2), (33, 2), (34, 3)])
def test_a_run_s_last_few_frames_go_with_the_window_before_them(tmp_path, scene, frames, n_frames, windows):
    """Windows of 16 frames (flush_every): a window is sent once 16 // 8 = 2 frames more are
    in, so that a run's last frame (fewer than 2) is sent with the window before it rather
    than alone; every frame is in the file once, in order, whatever the windows."""
    path = tmp_path / "r.rrd"
    with RerunRecorder(path, flush_every=16) as recorder:
        recorder.start(scene)
        for frame in frames[:n_frames]:
            recorder.log_frame(frame)
    chunks = _read(path)
    for entity in ("world/a/torso", "topology/hold/writhe", "metrics/zmp_margin_m/b", "topology/hold/writhe_matrix",
                   entity_path("tangles", "a-b", "paths")):
        assert len([c for c in chunks["/" + entity] if not c[0]]) == windows, entity
        assert _column(chunks, entity, "frame") == list(range(n_frames)), entity
    logged = _column(chunks, "metrics/zmp_margin_m/b", "Scalars:scalars")
    assert [v[0] for v in logged] == pytest.approx([f.scalars["zmp_margin_m/b"] for f in frames[:n_frames]],
                                                   nan_ok=True)


def test_scalars_read_back_as_logged(recorded, frames):
    _, chunks, _ = recorded
    writhe = [v[0] for v in _column(chunks, "topology/hold/writhe", "Scalars:scalars")]
    assert writhe == [f.pairs[0].actual.writhe for f in frames]  # float64, exact
    assert any(abs(w) > 1e-3 for w in writhe)
    target = [v[0] for v in _column(chunks, "topology/hold/center_2_target", "Scalars:scalars")]
    assert target == [f.pairs[0].target.center[1] for f in frames]
    zmp_b = [v[0] for v in _column(chunks, "metrics/zmp_margin_m/b", "Scalars:scalars")]
    assert [math.isnan(v) for v in zmp_b] == [k % 5 == 0 for k in range(N_FRAMES)]  # NaN kept as a gap


def test_tensors_read_back_as_logged(recorded, frames):
    _, chunks, _ = recorded
    for entity, matrix_of in (
        ("topology/hold/writhe_matrix", lambda f: f.pairs[0].writhe_matrix),
        ("topology/hold/desired_matrix", lambda f: f.pairs[0].desired_matrix),
        (entity_path("tangles", "a-b", "paths"), lambda f: f.tangles["a-b"]),
        (entity_path("tangles", "a-b", "segments"), lambda f: f.segment_writhe["a-b"]),
    ):
        tensors = _column(chunks, entity, "Tensor:data")
        assert len(tensors) == N_FRAMES
        for k in (0, 17, N_FRAMES - 1):
            (tensor,) = tensors[k]
            expected = matrix_of(frames[k])
            assert tensor["shape"] == list(expected.shape), entity
            got = np.array(tensor["buffer"], dtype=np.float32).reshape(expected.shape)
            np.testing.assert_array_equal(got, expected.astype(np.float32), err_msg=entity)
    ranges = _column(chunks, "topology/hold/writhe_matrix", "Tensor:value_range")
    pair = frames[3].pairs[0]
    bound = max(np.abs(pair.writhe_matrix).max(), np.abs(pair.desired_matrix).max())
    assert ranges[3][0] == pytest.approx([-bound, bound], rel=1e-6)


def test_static_meshes_once_per_geom(recorded, scene):
    _, chunks, recorder = recorded
    model = scene.model
    geoms = _robot_geoms(model)
    assert len(recorder.geom_entities) == len(geoms) == len(set(recorder.geom_entities))
    for g in geoms:
        body = model.body(model.geom_bodyid[g]).name  # "a/LForeArm"
        geom = model.geom(g).name.split("/", 1)[1]  # "l_forearm"
        entity = f"world/{body}/{geom}"
        entries = chunks.get("/" + entity, [])
        assert len(entries) == 1 and entries[0][0], f"{entity}: {len(entries)} chunks"
        (positions,) = entries[0][1].column("Mesh3D:vertex_positions").to_pylist()
        assert len(positions) > 8
    mesh_entities = [e for e, entries in chunks.items()
                     if any("Mesh3D:vertex_positions" in b.schema.names for _, b in entries)]  # fmt: skip
    assert len(mesh_entities) == len(geoms) + 1  # + the floor


def test_body_transforms_are_world_poses(recorded, scene, frames):
    """Transform3D per body = MjData xpos / xquat, quaternion reordered wxyz → xyzw."""
    _, chunks, _ = recorded
    model = scene.model
    body = model.body("b/LForeArm").id
    translation = _column(chunks, "world/b/LForeArm", "Transform3D:translation")
    quaternion = _column(chunks, "world/b/LForeArm", "Transform3D:quaternion")
    assert len(translation) == len(quaternion) == N_FRAMES
    k = 7
    np.testing.assert_allclose(translation[k][0], frames[k].body_xpos[body], atol=1e-6)
    w, x, y, z = frames[k].body_xquat[body]
    np.testing.assert_allclose(quaternion[k][0], [x, y, z, w], atol=1e-6)
    # a geom vertex placed by the body pose lands where MuJoCo puts the geom
    geom = model.geom("b/l_forearm").id
    (vertices,) = chunks["/world/b/LForeArm/l_forearm"][0][1].column("Mesh3D:vertex_positions").to_pylist()
    center_local = np.mean(np.array(vertices), axis=0)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, frames[k].body_xquat[body])
    center_world = rot.reshape(3, 3) @ center_local + frames[k].body_xpos[body]
    data = mujoco.MjData(model)
    qpos0, _ = initial_state(model, ROBOTS, {})
    data.qpos[:] = qpos0
    data.qpos[model.joint("b/LShoulderPitch").qposadr[0]] += 0.8 * math.sin(0.2 * k)
    data.qpos[model.joint("b/RShoulderPitch").qposadr[0]] += 0.8 * math.sin(0.2 * k)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(center_world, data.geom_xpos[geom], atol=1e-4)


def test_skeleton_strips(recorded, scene, frames):
    _, chunks, _ = recorded
    strips = _column(chunks, "world/a/skeleton", "LineStrips3D:strips")
    assert len(strips) == N_FRAMES
    edges = scene.skeleton_edges["a"]
    assert len(strips[5]) == len(edges)
    np.testing.assert_allclose(strips[5][2], frames[5].skeleton_points[edges[2]], atol=1e-6)


def test_file_is_complete_with_blueprint(recorded):
    path, _, _ = recorded
    reader = RrdReader(path)
    reader.store()  # needs the footer (manifest) that close() writes
    (blueprint,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=blueprint):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            (kind,) = batch.column("ViewBlueprint:class_identifier").to_pylist()[0]
            (name,) = batch.column("ViewBlueprint:display_name").to_pylist()[0]
            (origin,) = batch.column("ViewBlueprint:space_origin").to_pylist()[0]
            views[name] = (kind, origin)
    assert views["scene"] == ("3D", "world")
    assert views["hold: writhe"] == ("TimeSeries", "topology/hold")
    assert views["hold: T"] == ("Tensor", "topology/hold/writhe_matrix")
    assert views["hold: T_d"] == ("Tensor", "topology/hold/desired_matrix")
    assert views["a-b: segments"] == ("Tensor", entity_path("tangles", "a-b", "segments"))
    assert {"metrics", "timing [ms]", "hold: center", "hold: density [rad]", "a-b: paths"} <= set(views)


def test_close_after_interrupt_keeps_frames(tmp_path, scene, frames):
    """An exception mid-run: close() in the finally writes every frame logged so far."""
    path = tmp_path / "recording.rrd"
    recorder = RerunRecorder(path, flush_every=1000)
    logged = 0
    with pytest.raises(KeyboardInterrupt):
        try:
            recorder.start(scene)
            for frame in frames:
                if frame.frame == 23:
                    raise KeyboardInterrupt
                recorder.log_frame(frame)
                logged += 1
        finally:
            recorder.close()
    chunks = _read(path)
    assert _column(chunks, "topology/hold/writhe", "frame") == list(range(logged)) and logged == 23
    assert _column(chunks, "world/a/torso", "frame") == list(range(logged))
    RrdReader(path).store()
    recorder.close()  # idempotent


def test_close_without_waiting_then_close_completes_the_file(tmp_path, scene, frames):
    """close(wait=False) sends what is buffered and leaves the file's writer to finish (a
    run writes its results meanwhile): logging is refused from then on; close() then waits
    and writes the footer, and the file holds what a plain close() writes."""
    waited, later = tmp_path / "waited.rrd", tmp_path / "later.rrd"
    for path, waits in ((waited, (True,)), (later, (False, False, True))):
        recorder = RerunRecorder(path, recording_id="same", flush_every=16)
        recorder.start(scene)
        for frame in frames:
            recorder.log_frame(frame)
        for wait in waits:
            recorder.close(wait=wait)
            with pytest.raises(RuntimeError, match="close"):
                recorder.log_frame(frames[0])
    RrdReader(later).store()  # the footer is there
    a, b = _read(waited), _read(later)
    assert set(a) == set(b)
    for entity in ("topology/hold/writhe", "world/a/torso", "metrics/zmp_margin_m/b", "topology/hold/writhe_matrix"):
        for column in ("frame", "Scalars:scalars", "Transform3D:translation", "Tensor:data"):
            np.testing.assert_equal(_column(a, entity, column), _column(b, entity, column), err_msg=f"{entity} {column}")


def test_scalar_names_that_come_and_go_read_back_in_their_rows(tmp_path, scene, frames):
    """A scalar missing from some frames is NaN there, one that appears later is NaN before
    it, and a frame's dict in another order lands in the same columns (the window keeps
    the columns of a run's usual names as one slice)."""
    shuffled = []
    for frame in frames[:20]:
        scalars = dict(frame.scalars)
        k = frame.frame
        if k % 4 == 1:
            del scalars["penetration_m"]
        if k >= 7:
            scalars["late"] = float(k)
        if k % 3 == 2:
            scalars = dict(reversed(list(scalars.items())))
        shuffled.append(dataclasses.replace(frame, scalars=scalars))
    path = tmp_path / "r.rrd"
    with RerunRecorder(path, flush_every=8) as recorder:  # windows of 8: names change within and across them
        recorder.start(scene)
        for frame in shuffled:
            recorder.log_frame(frame)
    chunks = _read(path)
    def logged(entity):
        return [v[0] for v in _column(chunks, entity, "Scalars:scalars")]
    expected = [math.nan if k % 4 == 1 else 0.001 * k for k in range(20)]
    assert logged("metrics/penetration_m") == pytest.approx(expected, nan_ok=True)
    assert logged("metrics/late") == pytest.approx([math.nan] * 7 + [float(k) for k in range(7, 20)], nan_ok=True)
    assert logged("timing/control") == pytest.approx([1.0 + 0.01 * k for k in range(20)])
    assert _column(chunks, "metrics/late", "frame") == list(range(20))


def test_close_without_frames_or_start(tmp_path, scene):
    started = tmp_path / "started.rrd"
    recorder = RerunRecorder(started)
    recorder.start(scene)
    recorder.close()
    assert "/world/a/torso/chest" in _read(started)
    never = tmp_path / "never.rrd"
    RerunRecorder(never).close()
    assert never.is_file()


def test_misuse_is_reported(tmp_path, scene, frames):
    with pytest.raises(ValueError, match="flush_every"):
        RerunRecorder(tmp_path / "x.rrd", flush_every=0)
    recorder = RerunRecorder(tmp_path / "y.rrd")
    with pytest.raises(RuntimeError, match="start"):
        recorder.log_frame(frames[0])
    recorder.close()


TOY_MJCF = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.2 0  0 0 0.3"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="1 1 0.1"/>
    <body name="r/base" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2">
      <freejoint/>
      <geom name="r/sphere" type="sphere" size="0.05"/>
      <geom name="r/ellipsoid" type="ellipsoid" size="0.05 0.1 0.02" pos="0.2 0 0"/>
      <geom name="r/capsule" type="capsule" size="0.03 0.1" pos="0 0.2 0" euler="0.3 0.2 0.1"/>
      <geom name="r/cylinder" type="cylinder" size="0.04 0.07" pos="0 0 0.2"/>
      <geom name="r/box" type="box" size="0.01 0.02 0.03" pos="0.1 0.1 0" euler="0 0.5 0"/>
      <geom name="r/tetra" type="mesh" mesh="tetra" pos="-0.1 0 0"/>
      <geom type="box" size="0.01 0.01 0.01" pos="0 -0.2 0"/>
      <geom name="r/hidden" type="box" size="0.01 0.01 0.01" rgba="1 0 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_geom_meshes_match_mujoco_geoms(tmp_path):
    """Every primitive: the static mesh in the body frame, moved by the body pose, has the
    world bounding box of MuJoCo's geom (geom_aabb in the geom frame, rotated)."""
    model = mujoco.MjModel.from_xml_string(TOY_MJCF)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = SceneInfo("toy", "kinematic", model, ("r",), {"r": np.zeros((0, 2), int)}, {"r": (0, 0)},
                      (), {"r": ()}, 0.01)  # fmt: skip
    path = tmp_path / "toy.rrd"
    with RerunRecorder(path) as recorder:
        recorder.start(scene)
    chunks = _read(path)
    body = model.body("r/base").id
    rot_body = data.xmat[body].reshape(3, 3)
    names = ["sphere", "ellipsoid", "capsule", "cylinder", "box", "tetra", f"geom_{model.ngeom - 2}"]
    assert sorted(recorder.geom_entities) == sorted(f"world/r/base/{n}" for n in names)
    for name in names:
        geom = model.geom(f"r/{name}").id if not name.startswith("geom_") else int(name[5:])
        (vertices,) = chunks[f"/world/r/base/{name}"][0][1].column("Mesh3D:vertex_positions").to_pylist()
        world = np.array(vertices) @ rot_body.T + data.xpos[body]
        # the geom's own frame: vertices back into it, then compare with its local AABB
        local = (world - data.geom_xpos[geom]) @ data.geom_xmat[geom].reshape(3, 3)
        center, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
        tol = 0.05 * half.max() if model.geom_type[geom] in (2, 3, 4, 5) else 1e-6  # tessellation
        np.testing.assert_allclose(local.min(axis=0), center - half, atol=tol, err_msg=name)
        np.testing.assert_allclose(local.max(axis=0), center + half, atol=tol, err_msg=name)
        (rgba,) = chunks[f"/world/r/base/{name}"][0][1].column("Mesh3D:albedo_factor").to_pylist()
        r, g, b, a = (round(255 * c) for c in model.geom_rgba[geom])
        assert rgba == [(r << 24) | (g << 16) | (b << 8) | a], name  # packed RGBA32
    assert "/world/r/base/hidden" not in chunks and "/world/ground" not in chunks


def test_tensor_column_rows_are_the_sdks_own_encoding():
    """The batched tensor column holds, row for row, what ``rr.Tensor.columns`` encodes for
    each tensor alone (so the hand-assembled layout follows the installed SDK)."""
    from topo_nao.recording.columns import TensorColumn

    rng = np.random.default_rng(0)
    matrices = rng.normal(size=(5, 3, 4))
    ranges = np.stack([-np.abs(matrices).max(axis=(1, 2)), np.abs(matrices).max(axis=(1, 2))], axis=1)
    column = TensorColumn()
    data = column.tensors(matrices).as_arrow_array()
    value_range = column.value_ranges(ranges).as_arrow_array()
    assert len(data) == len(value_range) == 5
    for k in range(5):
        sdk = {c.component_descriptor().component: c.as_arrow_array()
               for c in rr.Tensor.columns(data=matrices[k].astype(np.float32), value_range=[ranges[k]])}
        assert data[k].equals(sdk["Tensor:data"][0]), k
        assert value_range[k].equals(sdk["Tensor:value_range"][0]), k


def test_transform_columns_are_the_sdks_own_encoding():
    """The pose columns built straight in arrow hold what ``rr.Transform3D.columns``
    encodes for the same translations and quaternions, row for row."""
    from topo_nao.recording.columns import TransformColumns

    rng = np.random.default_rng(1)
    translation = rng.normal(size=(6, 3)).astype(np.float32)
    quaternion = rng.normal(size=(6, 4)).astype(np.float32)
    ours = TransformColumns().columns(translation.copy(), quaternion.copy())
    sdk = rr.Transform3D.columns(translation=translation, quaternion=quaternion)
    assert [c.component_descriptor() for c in ours] == [c.component_descriptor() for c in sdk]
    for mine, theirs in zip(ours, sdk):
        assert mine.as_arrow_array().equals(theirs.as_arrow_array())


def test_pose_columns_of_many_bodies_are_each_body_s_own():
    """``TransformColumns.bodies`` (one arrow array per component for all bodies, a slice
    each) gives every body the columns ``columns`` builds for it alone."""
    from topo_nao.recording.columns import TransformColumns

    rng = np.random.default_rng(3)
    translation = rng.normal(size=(5, 7, 3)).astype(np.float32)
    quaternion = rng.normal(size=(5, 7, 4)).astype(np.float32)
    columns = TransformColumns()
    for k, body in enumerate(columns.bodies(translation, quaternion)):
        alone = columns.columns(translation[k].copy(), quaternion[k].copy())
        assert [c.component_descriptor() for c in body] == [c.component_descriptor() for c in alone]
        for mine, theirs in zip(body, alone):
            assert mine.as_arrow_array().equals(theirs.as_arrow_array()), k


def test_scalar_and_strip_columns_are_the_sdks_own_encoding():
    """The scalar and line-strip columns built straight in arrow hold what
    ``rr.Scalars.columns`` and ``rr.LineStrips3D.columns(...).partition`` encode for the same
    values (NaN scalars included), row for row."""
    from topo_nao.recording.columns import ScalarColumns

    columns = ScalarColumns()
    values = np.array([0.25, math.nan, -3.0, 1e-9, math.nan])
    (ours,), (sdk,) = columns.scalars(values.copy()), list(rr.Scalars.columns(scalars=values))
    assert ours.component_descriptor() == sdk.component_descriptor()
    mine, theirs = ours.as_arrow_array(), sdk.as_arrow_array()
    assert mine.type == theirs.type and mine.offsets.equals(theirs.offsets)
    assert mine.values.null_count == theirs.values.null_count == 0
    np.testing.assert_array_equal(mine.values.to_numpy(), theirs.values.to_numpy())  # NaN where NaN
    segments = np.random.default_rng(2).normal(size=(3, 5, 2, 3))
    (ours,) = columns.strips(segments)
    (sdk,) = list(rr.LineStrips3D.columns(strips=segments.astype(np.float32).reshape(15, 2, 3)).partition(np.full(3, 5)))
    assert ours.component_descriptor() == sdk.component_descriptor()
    assert ours.as_arrow_array().type == sdk.as_arrow_array().type
    assert ours.as_arrow_array().equals(sdk.as_arrow_array())


@pytest.mark.slow  # a recorded run in a process of its own
def test_a_recorded_run_imports_no_pyarrow_compute(tmp_path):
    """The recorder builds its columns without ``pyarrow.compute`` (~0.15 s to import: a
    tenth of a short run); the control: the SDK's own tensor column imports it."""
    import subprocess
    import sys

    code = ("import sys, pathlib; from topo_nao.scenario import load_scenario; "
            "from topo_nao.sim.simulation import Simulation; from topo_nao.recording.recorder import RerunRecorder; "
            "sim = Simulation(load_scenario('holding', {'duration': 0.2})); "
            f"sim.run([RerunRecorder(pathlib.Path({str(tmp_path / 'r.rrd')!r}), flush_every=3)]); "
            "before = 'pyarrow.compute' in sys.modules; import numpy as np, rerun as rr; "
            "rr.Tensor.columns(data=np.zeros((1, 1), np.float32)); print(before, 'pyarrow.compute' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]


def test_sim_time_is_logged_in_whole_rounded_nanoseconds():
    """Rerun truncates float seconds: frame 205 at 0.02 s a frame was logged at 4.099999999 s."""
    from topo_nao.recording.columns import sim_time_ns

    times = 0.02 * np.arange(2000)
    as_float = rr.TimeColumn("sim_time", duration=times).as_arrow_array().to_numpy()
    assert as_float[205] == 4_099_999_999  # what float seconds give
    ours = rr.TimeColumn("sim_time", duration=sim_time_ns(times)).as_arrow_array().to_numpy()
    assert np.array_equal(ours, 20_000_000 * np.arange(2000))


def test_every_nth_frame_makes_records_only_for_the_frames_it_logs():
    """``recording.every: n``'s recorder is asked before a frame's record is made: frames
    off its grid get none (only their poses are kept); when the run stops off the grid its
    last frame's record is made at the close from those poses, equal to the record made in
    the frame itself."""
    from topo_nao.app.run import _EveryNth
    from topo_nao.observe.observer import RunObserver
    from topo_nao.scenario import load_scenario
    from topo_nao.sim.simulation import Simulation

    from scenario_data import KeptFrames as Keep

    made = []
    original = RunObserver.frame_record

    def counted(self, obs, poses=None):
        made.append(obs.frame)
        return original(self, obs, poses)

    def run(recorder, last_frame):
        made.clear()
        sim = Simulation(load_scenario("holding", {"duration": 0.2}))  # frames 0 … 10
        sim.run([recorder if last_frame == "plain" else _EveryNth(recorder, 4, sim.observer, last_frame)])
        return list(made)

    every, grid_only, plain = Keep(), Keep(), Keep()
    RunObserver.frame_record = counted
    try:
        assert run(every, 10**9) == [0, 4, 8, 10]  # as a run stopped at frame 10: its record made at the close
        assert run(grid_only, 10) == [0, 4, 8, 10]  # the run's last frame, known: made in the frame
        assert run(plain, "plain") == list(range(11))
    finally:
        RunObserver.frame_record = original
    assert [f.frame for f in every.frames] == [0, 4, 8, 10] == [f.frame for f in grid_only.frames]
    by_frame = {f.frame: f for f in plain.frames}
    for recorded in (*every.frames, *grid_only.frames):
        same = by_frame[recorded.frame]
        for name in ("body_xpos", "body_xquat", "skeleton_points"):
            np.testing.assert_array_equal(getattr(recorded, name), getattr(same, name))
        assert recorded.scalars.keys() == same.scalars.keys() and recorded.time == same.time


def test_a_run_waits_for_its_recording_after_writing_its_results(tmp_path, monkeypatch):
    """run_scenario's recorder sends its frames at the end of the frame loop and waits for
    the file's writer only once the results are written: at that wait metrics.json and the
    tables are there, and when run_scenario returns the .rrd is complete (its footer
    read) with every frame."""
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    out = tmp_path / "run"
    seen = []
    finish = RerunRecorder._finish

    def watched(self):
        seen.append(sorted(p.name for p in out.iterdir()))
        finish(self)

    monkeypatch.setattr(RerunRecorder, "_finish", watched)
    result = run_scenario(load_scenario("holding", {"duration": 0.2}), out, recording=True, progress=False,
                          log=lambda *a, **k: None)
    assert seen and {"metrics.json", "timeseries.csv", "joints.csv"} <= set(seen[0])  # the first call waits
    RrdReader(out / "recording.rrd").store()  # the footer is written
    assert _column(_read(out / "recording.rrd"), "topology/hold/writhe", "frame") == list(range(result.metrics["frames"]))
