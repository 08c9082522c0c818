"""Rerun recordings: a real short episode written and read back, `rerun rrd verify`,
the suite-wide class table, recordings built from demonstration folders."""

from __future__ import annotations

import subprocess
import warnings

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from ecl_sim.catalog import CATALOG  # noqa: E402
from ecl_sim.recording import (CLASS_NAMES, EpisodeRecorder, annotation_context,  # noqa: E402
                               class_color, class_id, concept_class_map, instance_classes,
                               read_recording)
from ecl_sim.viewer import ViewError, acted_on, rerun_binary, target_kind, view  # noqa: E402

SIZE = 96
SCENE = "kitchen_0000_p0"
ACTIONS = ["MoveAhead", "RotateLeft", "LookDown", "MoveAhead", "PickupObject"]


@pytest.fixture(autouse=True)
def strict():
    """Strict mode: a malformed archetype raises instead of being warned about and dropped."""
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)


def _spec():
    from ecl_sim.splits import load_scene
    try:
        return load_scene(SCENE)
    except FileNotFoundError:  # scenes/ not generated in this checkout: make the same scene
        from ecl_sim.splits import SceneRef, generate_ref
        return generate_ref(SceneRef("train", "kitchen", 0, 0))


@pytest.fixture(scope="module")
def episode():
    """A real episode: reset + a few steps at 96x96 (obs, info, action per step)."""
    import gymnasium as gym

    import ecl_sim  # noqa: F401
    env = gym.make("ECLSim/Household-v0", width=SIZE, height=SIZE).unwrapped
    try:
        try:
            from ecl_sim.splits import find_scene
            find_scene(SCENE)
            options = {"scene": SCENE}
        except FileNotFoundError:  # scenes/ not generated in this checkout
            options = {"spec": _spec()}
        obs, info = env.reset(seed=0, options=options)
        steps = [(obs, info, None)]
        for name in ACTIONS:
            action = {"action": name}
            if name == "PickupObject":  # an empty mask: a failed action, logged as such
                action["mask"] = np.zeros((SIZE, SIZE), bool)
            obs, _, _, _, info = env.step(action)
            steps.append((obs, info, action))
    finally:
        env.close()
    return steps


def _agent_layers(obs, k):
    """What an agent might log: estimated depth, uncertainty, concept masks, BEV maps."""
    h = w = 40
    sem = np.zeros((h, w), np.uint8)
    sem[5:9, 5:12] = class_id("CounterTop")
    obstacle = np.zeros((h, w), bool)
    obstacle[0, :] = True
    explored = np.zeros((h, w), bool)
    explored[: 10 + 5 * k, :] = True
    return {"depth": obs["depth"] * 1.02, "depth_sigma": np.full_like(obs["depth"], 0.05),
            "concept_mask": {"CounterTop": obs["instance"] == 1},
            "bev_semantic": sem, "bev_obstacle": obstacle, "bev_explored": explored,
            "bev_frame": (0.0, 0.0, 0.1), "nav_goal": (2.0, 1.5)}


def _record(path, episode, **kw):
    with EpisodeRecorder(path, "Put a washed apple on the counter.", SIZE, SIZE, **kw) as rec:
        for k, (obs, info, action) in enumerate(episode):
            rec.log_step(k, obs, info, action=action, subgoal=f"GotoLocation countertop ({k // 3})",
                         agent_layers=_agent_layers(obs, k) if k % 2 else None)
    return path


def _verify(path):
    cmd = rerun_binary()
    if cmd is None:
        pytest.skip("the `rerun` binary is not installed")
    out = subprocess.run(cmd + ["rrd", "verify", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


EXPECTED = {
    "/": {"AnnotationContext:context"},
    "/world": {"ViewCoordinates:xyz"},
    "/world/camera": {"Pinhole:image_from_camera", "Pinhole:resolution", "Pinhole:camera_xyz",
                      "Transform3D:translation", "Transform3D:mat3x3"},
    "/world/camera/rgb": {"EncodedImage:blob", "EncodedImage:media_type"},
    "/world/camera/depth": {"DepthImage:buffer", "DepthImage:format", "DepthImage:meter"},
    "/world/camera/depth_est": {"EncodedDepthImage:blob"},
    "/world/camera/depth_sigma": {"EncodedDepthImage:blob"},
    "/world/camera/masks/gt": {"SegmentationImage:buffer", "SegmentationImage:format"},
    "/world/camera/masks/concepts": {"SegmentationImage:buffer"},
    "/world/trajectory/path": {"LineStrips3D:strips"},
    "/world/nav_goal": {"Points3D:positions"},
    "/bev/gt/map": {"EncodedImage:blob"},
    "/bev/gt/path": {"Points2D:positions"},
    "/bev/gt/agent": {"Arrows2D:origins", "Arrows2D:vectors"},
    "/bev/gt/goal": {"Points2D:positions", "Points2D:radii"},
    "/bev/agent/map": {"EncodedImage:blob"},
    "/bev/agent/layers/semantic": {"SegmentationImage:buffer"},
    "/bev/agent/layers/obstacle": {"EncodedImage:blob"},
    "/bev/agent/layers/explored": {"EncodedImage:blob"},
    "/bev/agent/goal": {"Points2D:positions"},
    "/log/instruction": {"TextLog:text"},
    "/log/subgoal": {"TextLog:text"},
    "/log/action": {"TextLog:text", "TextLog:level"},
    "/metrics/goal_conditions": {"Scalars:scalars"},
    "/metrics/steps": {"Scalars:scalars"},
}


def test_episode_recording_roundtrip(tmp_path, episode):
    path = _record(tmp_path / "ep.rrd", episode)
    r = read_recording(path)
    assert r["application_id"] == "ecl_sim" and r["has_blueprint"]
    for ent, comps in EXPECTED.items():
        assert ent in r["entity_paths"], ent
        assert comps <= set(r["components"][ent]), (ent, r["components"][ent])
    n = len(episode)
    assert r["frames"] == n and r["steps"] == list(range(n))
    assert r["rows"]["/world/camera/rgb"] == n and r["rows"]["/world/camera/depth"] == n
    assert r["rows"]["/world/camera/depth_est"] == len(range(1, n, 2))
    est = r["depth"](1, "/world/camera/depth_est")  # a 16-bit PNG, back at mm precision
    assert est.dtype == np.float32 and np.abs(est - episode[1][0]["depth"] * 1.02).max() <= 6e-4
    assert np.abs(r["depth"](1, "/world/camera/depth_sigma") - 0.05).max() <= 6e-4
    for k, (obs, info, _) in enumerate(episode):
        depth = r["depth"](k)
        assert depth.shape == (SIZE, SIZE) and depth.dtype == np.float32
        # Default depth_format "u16": millimetres, the dataset's precision.
        assert np.abs(depth - obs["depth"]).max() <= 0.0005 + 1e-6
        classes = instance_classes(obs["instance"], info["privileged"]["instances"])
        assert np.array_equal(r["image"](k, "/world/camera/masks/gt"), classes)
        rgb = r["image"](k, "/world/camera/rgb")
        assert rgb.shape == (SIZE, SIZE, 3)
        assert np.abs(rgb.astype(int) - obs["rgb"]).mean() < 8  # JPEG, not lossless
    assert r["image"](1, "/world/camera/masks/concepts").max() in (0, class_id("CounterTop"))
    # The ground-truth BEV: the agent's cell is drawn free (light) where the path puts it.
    from ecl_sim.recording import GridBev
    bev = r["image"](None, "/bev/gt/map")
    grid = GridBev(episode[0][1]["privileged"]["navigable"])
    assert bev.shape == grid.image.shape
    for _, info, _ in episode:
        a = info["privileged"]["agent"]
        u, v = grid.to_px(a["x"], a["y"])
        assert bev[int(v), int(u)].min() > 200
    dots = r["latest"]("/bev/gt/path", "Points2D:positions")
    assert np.allclose(dots[-1], grid.to_px(a["x"], a["y"]))
    texts = [t for _, e, t in r["text"] if e == "/log/action"]
    assert texts == [f"{a['action']}: ok" if i["success"]
                     else f"{a['action']}: failed ({i['error']})" for _, i, a in episode[1:]]
    assert texts[-1] == "PickupObject: failed (empty mask)"
    assert (0, "/log/instruction", "Put a washed apple on the counter.") in r["text"]
    _verify(path)


def test_float_depth_is_exact(tmp_path, episode):
    path = _record(tmp_path / "f32.rrd", episode, depth_format="f32")
    r = read_recording(path)
    for k, (obs, _, _) in enumerate(episode):
        assert np.array_equal(r["depth"](k), obs["depth"])  # float32 metres, bit for bit
    _verify(path)


def test_recorders_coexist(tmp_path, episode):
    a = EpisodeRecorder(tmp_path / "a.rrd", "a", SIZE, SIZE)
    b = EpisodeRecorder(tmp_path / "b.rrd", "b", SIZE, SIZE)
    for k, (obs, info, action) in enumerate(episode):
        a.log_step(k, obs, info, action=action)
        if k < 3:
            b.log_step(k, obs, info, action=action)
    a.close()
    b.close()
    ra, rb = read_recording(tmp_path / "a.rrd"), read_recording(tmp_path / "b.rrd")
    assert ra["frames"] == len(episode) and rb["frames"] == 3
    assert ra["recording_id"] != rb["recording_id"]
    assert rr.get_global_data_recording() is None  # never touched the global stream
    with pytest.raises(RuntimeError):
        a.log_step(99, *episode[0][:2])


def test_class_table_is_fixed():
    assert CLASS_NAMES[0] == "background"
    assert list(CLASS_NAMES[1:]) == list(CATALOG)
    assert class_id("Apple") == 1 + list(CATALOG).index("Apple")
    assert class_id("NotAClass") == 0
    colors = [class_color(i) for i in range(len(CLASS_NAMES))]
    assert colors == [class_color(i) for i in range(len(CLASS_NAMES))]  # deterministic
    assert len(set(colors)) == len(colors)
    ctx = annotation_context()
    assert ctx is not None
    inst = np.array([[0, 1, 2], [7, 99, 2]], np.int32)
    table = {1: ("Apple_0", "Apple"), 2: ("Fridge_0", "Fridge")}
    assert instance_classes(inst, table).tolist() == [
        [0, class_id("Apple"), class_id("Fridge")], [0, 0, class_id("Fridge")]]
    m = concept_class_map({"Mug": inst == 1, "Cup": inst == 2}, inst.shape)
    assert m.tolist() == [[0, class_id("Mug"), class_id("Cup")], [0, 0, class_id("Cup")]]


def test_bad_agent_layer_is_refused(tmp_path, episode):
    with EpisodeRecorder(tmp_path / "x.rrd", "", SIZE, SIZE) as rec:
        with pytest.raises(ValueError, match="unknown agent layers"):
            rec.log_step(0, *episode[0][:2], agent_layers={"depht": episode[0][0]["depth"]})


def test_view_builds_recording_from_demonstration(tmp_path):
    from ecl_sim import dataset as ds
    from ecl_sim.generate import SyntheticProducer, generate
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        generate("train", 1, tmp_path / "data", workers=0, progress=False, scenes=[SCENE],
                 producer=SyntheticProducer(width=32, height=24, steps=6))
    traj = ds.trajectory_dirs(tmp_path / "data", "train")[0]
    assert target_kind(traj) == "trajectory"
    out = view(traj, save=tmp_path / "demo.rrd")
    r = read_recording(out)
    data = ds.load_trajectory(traj)
    assert r["frames"] == data["frames"]
    for i in range(data["frames"]):
        assert np.array_equal(r["depth"](i), ds.load_frame(traj, i)["depth"])  # lossless
    actions = [t for _, e, t in r["text"] if e == "/log/action"]
    assert [a.split(":")[0].split()[0] for a in actions] == \
        [lo["api_action"]["action"] for lo in data["plan"]["low_actions"]]
    _verify(out)
    # An .rrd target is copied by --save; a bad target is refused with a clear message.
    assert read_recording(view(out, save=tmp_path / "copy.rrd"))["frames"] == data["frames"]
    with pytest.raises(ViewError, match="no such file"):
        view(tmp_path / "missing.rrd", save=tmp_path / "y.rrd")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ViewError):
        target_kind(tmp_path / "notes.txt")


def test_depth_back_projects_where_the_renderer_saw_it(tmp_path, episode):
    """The logged pinhole + camera pose (RDF) put each depth pixel back on the ray the
    renderer drew it along: re-projecting with PyBullet's own matrices gives the pixel."""
    from ecl_sim.camera import CameraPose, projection_matrix, view_matrix
    path = _record(tmp_path / "bp.rrd", episode, depth_format="f32")
    r = read_recording(path)
    K = np.array(r["latest"]("/world/camera", "Pinhole:image_from_camera")[0]).reshape(3, 3).T
    assert r["latest"]("/world/camera", "Pinhole:camera_xyz") == [[3, 2, 5]]  # RDF
    v, u = np.mgrid[4:SIZE:9, 4:SIZE:9]
    for k, (obs, info, _) in enumerate(episode):
        R = np.array(r["latest"]("/world/camera", "Transform3D:mat3x3", k)[0]).reshape(3, 3).T
        t = np.array(r["latest"]("/world/camera", "Transform3D:translation", k)[0])
        d = r["depth"](k)[v, u]
        pix = np.stack([u.ravel() + 0.5, v.ravel() + 0.5, np.ones(u.size)])
        world = R @ (np.linalg.inv(K) @ pix * d.ravel()) + t[:, None]
        view = np.array(view_matrix(CameraPose(**info["privileged"]["agent"]))).reshape(4, 4).T
        proj = np.array(projection_matrix(SIZE, SIZE)).reshape(4, 4).T
        clip = proj @ view @ np.vstack([world, np.ones(u.size)])
        ndc = clip[:2] / clip[3]
        px = np.stack([(ndc[0] + 1) / 2 * SIZE, (1 - ndc[1]) / 2 * SIZE])
        assert np.abs(px - pix[:2]).max() < 0.05, k


def test_view_replays_an_evaluation_episode(tmp_path, episode):
    import json
    (tmp_path / "scene.json").write_text(_spec().to_json())  # a scene spec file works too
    ep = {"scene": "scene.json", "seed": 0, "instruction": "look around",
          "image_size": {"height": SIZE, "width": SIZE},
          "actions": ["MoveAhead", {"action": "RotateLeft"}, "Stop"]}
    (tmp_path / "ep.json").write_text(json.dumps(ep))
    assert target_kind(tmp_path / "ep.json") == "episode"
    out = view(tmp_path / "ep.json", save=tmp_path / "ep.rrd")
    r = read_recording(out)
    assert r["frames"] == 4
    assert [t for _, e, t in r["text"] if e == "/log/action"][-1] == "Stop: ok"
    # An episode record naming its recording opens that recording.
    (tmp_path / "ep2.json").write_text(json.dumps({"recording": "ep.rrd", "success": True}))
    assert read_recording(view(tmp_path / "ep2.json", save=tmp_path / "ep2.rrd"))["frames"] == 4


def test_expert_demonstration_masks_have_the_target_class(tmp_path):
    """A real expert demonstration (ecl_sim.generate) viewed from its files: instance ids
    are mapped to classes through the scene spec, so every interaction mask lies on
    pixels of its target's class."""
    from ecl_sim import dataset as ds
    from ecl_sim.generate import generate
    from ecl_sim.splits import scene_path
    from ecl_sim.viewer import record_trajectory
    spec = _spec()
    path = scene_path("train", spec.scene_id, tmp_path / "scenes")
    path.parent.mkdir(parents=True)
    path.write_text(spec.to_json())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = generate("train", 1, tmp_path / "data", workers=0, progress=False, width=64,
                     height=64, scenes=[spec.scene_id], scenes_root=tmp_path / "scenes",
                     max_attempts=8)
    if not s["accepted"]:
        pytest.skip(f"no demonstration generated: rejected {s['rejected_by_reason']}, "
                    f"crashes {s['crashes']}")
    traj = ds.trajectory_dirs(tmp_path / "data", "train")[0]
    r = read_recording(record_trajectory(traj, tmp_path / "demo.rrd",
                                         scenes_root=tmp_path / "scenes"))
    data = ds.load_trajectory(traj)
    assert r["frames"] == data["frames"]
    classes = {t.id: t.cls for t in spec.things()}
    checked = 0
    for i, low in enumerate(data["plan"]["low_actions"]):
        rle = low["discrete_action"]["args"].get("mask")  # ALFRED: navigation has none
        target = acted_on(low["api_action"])
        if not rle or target not in classes:
            continue
        mask = ds.decode_mask(rle, (64, 64))
        gt = r["image"](i, "/world/camera/masks/gt")
        assert (gt[mask] == class_id(classes[target])).all(), (i, target)
        assert np.array_equal(r["image"](i, "/world/camera/masks/concepts") > 0, mask)
        checked += 1
    assert checked >= 1
    _verify(tmp_path / "demo.rrd")
