"""The camera, its calibration and the block detector (rx200_opt.perception), on rendered and saved frames.

Rendering is slow on software Mesa, so a few frames are rendered once per module (the colour card and
two scenes) and saved; most tests run on the saved frames through :class:`FileCamera`.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rx200_opt.cli import main
from rx200_opt.errors import CalibrationError, CameraError, FrameError, PerceptionError, RX200Error
from rx200_opt.perception import (
    BOARD_TAGS,
    REFERENCE_BLOCKS,
    CameraCalibration,
    FileCamera,
    Frame,
    Intrinsics,
    MujocoCamera,
    SensorModel,
    calibrate,
    detect,
    observe,
    tag_image,
)
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK, Block, Scene
from rx200_opt.sim.camera_truth import VISIBLE_FRACTION, match, true_blocks
from rx200_opt.sim.staging import stage
from rx200_opt.tasks.scenes import random_scene


def _touching_scene() -> Scene:
    """Two large blocks side by side (0.5 mm apart), a small one against a large one, a rotated pair."""
    g = 0.0005
    return Scene([
        Block("red_a", (-0.10, 0.20, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK, "red"),
        Block("red_b", (-0.10 + LARGE_BLOCK + g, 0.20, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK, "red"),
        Block("blue_s", (0.10, 0.20, SMALL_BLOCK / 2), 0.0, SMALL_BLOCK, "blue"),
        Block("green", (0.10 + (LARGE_BLOCK + SMALL_BLOCK) / 2 + g, 0.20, LARGE_BLOCK / 2), 0.0, LARGE_BLOCK, "green"),
        Block("violet", (0.0, 0.30, LARGE_BLOCK / 2), 0.6, LARGE_BLOCK, "violet"),
        Block("yellow", (0.0, 0.30, LARGE_BLOCK + SMALL_BLOCK / 2), -0.3, SMALL_BLOCK, "yellow"),
    ])  # fmt: skip


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """The colour card and two scenes, rendered once: frames saved, truth from segmentation."""
    out = tmp_path_factory.mktemp("frames")
    model, data = stage(Scene(REFERENCE_BLOCKS))
    with MujocoCamera(model, data, seed=3) as cam:
        ref = cam.read()
        true_pose = cam.true_pose()
    ref.save(out / "card.npz")
    calib = calibrate(ref, blocks=REFERENCE_BLOCKS)
    calib.save(out / "calibration.json")
    scenes = {}
    for name, scene in (("level3", random_scene(11, 12, 1, 3)), ("touching", _touching_scene())):
        model, data = stage(scene)
        with MujocoCamera(model, data, seed=5) as cam:
            frame = cam.read()
            truth = true_blocks(model, data, scene, cam.segmentation(), cam.exact_depth(), true_pose,
                                cam.intrinsics.K)  # fmt: skip
        frame.save(out / f"{name}.npz")
        scenes[name] = truth
    return {"dir": out, "calib": calib, "true_pose": true_pose, "truth": scenes}


def test_calibration_recovers_the_true_camera_pose(rig):
    """The tag calibration puts the camera within 2 mm and 0.2 degrees of the simulator's pose."""
    calib, T_true = rig["calib"], rig["true_pose"]
    T = calib.T_world_camera
    dR = T[:3, :3].T @ T_true[:3, :3]
    angle = math.degrees(math.acos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.002
    assert angle < 0.2
    assert sorted(calib.tag_ids) == sorted(t.id for t in BOARD_TAGS)
    assert calib.rms < 1.0


@pytest.mark.parametrize("name", ["level3", "touching"])
def test_detections_match_the_segmentation_truth(rig, name):
    """Every block whose top face shows is detected, with its colour and size, within 2 mm and 3 degrees."""
    frame = FileCamera(rig["dir"] / f"{name}.npz").read()
    detections = detect(frame, rig["calib"])
    truth = rig["truth"][name]
    matches = match(truth, detections)
    assert sum(t.visible >= VISIBLE_FRACTION for t in truth) >= 6
    assert all(m.detection is not None for m in matches), [m.truth.name for m in matches if m.detection is None]
    assert all(m.truth is not None for m in matches), "false positives"
    for m in matches:
        assert (m.detection.color, m.detection.size) == (m.truth.color, m.truth.size), m.truth.name
        assert m.detection.level == m.truth.level, m.truth.name
        assert m.xy_error < 0.002 and abs(m.z_error) < 0.003, (m.truth.name, m.xy_error, m.z_error)
        assert m.yaw_error < math.radians(3.0), (m.truth.name, math.degrees(m.yaw_error))


def test_a_saved_frame_replays_to_the_same_detections(rig, tmp_path):
    """Saving a frame and reading it back through FileCamera gives the same detections, to the bit."""
    frame = Frame.load(rig["dir"] / "level3.npz")
    frame.save(tmp_path / "again.npz")
    again = FileCamera(tmp_path).read()
    assert np.array_equal(frame.rgb, again.rgb) and np.array_equal(frame.depth, again.depth)
    assert frame.intrinsics == again.intrinsics and frame.timestamp == again.timestamp
    a, b = detect(frame, rig["calib"]), detect(again, rig["calib"])
    assert [d.to_dict() for d in a] == [d.to_dict() for d in b]


def test_the_calibration_file_round_trips_and_a_bad_one_is_a_typed_error(rig, tmp_path):
    """A saved calibration loads back equal; a file that does not parse raises CalibrationError naming it."""
    loaded = CameraCalibration.load(rig["dir"] / "calibration.json")
    assert np.allclose(loaded.T_camera_world, rig["calib"].T_camera_world)
    assert loaded.colors.keys() == rig["calib"].colors.keys()
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CalibrationError, match=r"bad\.json"):
        CameraCalibration.load(bad)
    data = rig["calib"].to_dict()
    data["T_camera_world"] = [[1, 2], [3, 4]]
    bad.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="T_camera_world"):
        CameraCalibration.load(bad)


def test_frames_of_the_wrong_shape_or_dtype_are_refused():
    """Wrong dtype, shape, size against the intrinsics, or NaN depth: FrameError saying what is wrong."""
    intr = Intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    rgb, depth = np.zeros((480, 640, 3), np.uint8), np.ones((480, 640), np.float32)
    with pytest.raises(FrameError, match="uint8"):
        Frame(rgb.astype(np.float32), depth, intr)
    with pytest.raises(FrameError, match="float32"):
        Frame(rgb, depth.astype(np.uint16), intr)
    with pytest.raises(FrameError, match=r"must be the same size"):
        Frame(rgb[:100], depth[:100], intr)
    with pytest.raises(FrameError, match="finite"):
        Frame(rgb, np.full((480, 640), np.nan, np.float32), intr)
    with pytest.raises(FrameError):
        Intrinsics(-1.0, 600.0, 319.5, 239.5, 640, 480)


def test_files_that_are_not_frames_and_masks_that_do_not_fit_are_typed_errors(rig, tmp_path):
    """A file that is not a saved frame, or a mask of another shape, is a FrameError naming the problem."""
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(FrameError, match=r"junk\.npz"):
        FileCamera(junk).read()
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(FrameError, match="missing rgb"):
        Frame.load(tmp_path / "other.npz")
    frame = Frame.load(rig["dir"] / "level3.npz")
    with pytest.raises(FrameError, match="mask"):
        detect(frame, rig["calib"], mask=np.zeros((10, 10), dtype=bool))
    with pytest.raises(CameraError, match="replayed"):
        cam = FileCamera(rig["dir"] / "level3.npz")
        cam.read()
        cam.read()


def test_no_tags_in_view_and_depth_all_zero_are_typed_errors(rig):
    """A frame without tags, or with no depth returns, cannot be calibrated or detected in: typed errors."""
    frame = Frame.load(rig["dir"] / "card.npz")
    blank = Frame(np.full_like(frame.rgb, 200), frame.depth, frame.intrinsics)
    with pytest.raises(CalibrationError, match="tags in view"):
        calibrate(blank)
    dark = Frame(frame.rgb, np.zeros_like(frame.depth), frame.intrinsics)
    with pytest.raises(CalibrationError, match="all zero"):
        calibrate(dark)
    with pytest.raises(PerceptionError, match="all zero"):
        detect(dark, rig["calib"])
    no_colors = rig["calib"].with_colors({})
    with pytest.raises(PerceptionError, match="colour references"):
        detect(frame, no_colors)


def test_a_mask_hides_what_it_covers(rig):
    """Pixels in the mask (say the arm's) yield nothing: masking a block's pixels removes its detection."""
    frame = Frame.load(rig["dir"] / "level3.npz")
    dets = detect(frame, rig["calib"])
    target = dets[0]
    uv, _ = rig["calib"].project(np.column_stack([target.corners, np.full(4, target.top)]))
    mask = np.zeros(frame.shape, dtype=bool)
    lo, hi = np.floor(uv.min(axis=0)).astype(int) - 25, np.ceil(uv.max(axis=0)).astype(int) + 25
    mask[lo[1] : hi[1], lo[0] : hi[0]] = True
    after = observe(frame, rig["calib"], mask=mask).detections
    assert not any(np.linalg.norm(d.position - target.position) < 0.01 for d in after)
    assert len(after) < len(dets)


def test_the_depth_noise_grows_with_distance_squared():
    """The sensor model's depth RMS at 1 m is the table's (2-3 mm at 1280 px wide), 4x at 2 m; seeded."""
    sensor = SensorModel()
    rms = []
    for z in (1.0, 2.0):
        depth = np.full((100, 1280), z)
        noisy = sensor.apply_depth(depth, 912.0, np.random.default_rng(0))
        assert (noisy > 0).all()
        rms.append(float(np.sqrt(np.mean((noisy - z) ** 2))))
    assert 0.0018 < rms[0] < 0.0032
    assert 3.0 < rms[1] / rms[0] < 5.0
    again = sensor.apply_depth(np.full((100, 1280), 1.0), 912.0, np.random.default_rng(0))
    assert np.array_equal(again, sensor.apply_depth(np.full((100, 1280), 1.0), 912.0, np.random.default_rng(0)))
    # a step leaves a band without returns left of the nearer surface (the stereo shadow), as wide as the
    # disparity step: 912 px x 50 mm x (1 / 0.95 - 1 / 1) m^-1 = 2.4 px, so 2 columns
    step = np.full((50, 1280), 1.0)
    step[:, 50:] = 0.95
    holes = sensor.apply_depth(step, 912.0, np.random.default_rng(1)) == 0
    assert holes[:, 48:50].all() and not holes[:, :45].any() and not holes[:, 52:].any()


def test_tag_images_come_from_the_library_and_are_checked():
    """The tag images are tagStandard41h12's (9 x 9 cells, 0 and 255); an unknown id is an InputError."""
    img = tag_image(0)
    assert img.shape == (9, 9) and set(np.unique(img)) <= {0, 255}
    assert not np.array_equal(img, tag_image(1))
    with pytest.raises(RX200Error):
        tag_image(-1)


def test_a_camera_without_gl_names_the_packages(monkeypatch):
    """Where EGL cannot be loaded, MujocoCamera raises CameraError naming the Debian packages."""
    import mujoco.egl

    def no_gl(*args, **kwargs):
        raise ImportError("libEGL.so.1: cannot open shared object file")

    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(mujoco.egl, "GLContext", no_gl)
    model, data = stage(Scene())
    with pytest.raises(CameraError, match="libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libgbm1"):
        MujocoCamera(model, data)


def test_the_camera_command_detects_in_a_saved_frame(rig, capsys):
    """``rx200-opt camera --frame F --calibration C --json`` prints the blocks and the calibration's RMS."""
    code = main(["camera", "--frame", str(rig["dir"] / "touching.npz"), "--calibration",
                 str(rig["dir"] / "calibration.json"), "--json"])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    data = json.loads(out.out)
    assert data["calibration_rms"] == pytest.approx(rig["calib"].rms)
    assert {(b["color"], b["size"]) for b in data["blocks"]} >= {("red", LARGE_BLOCK), ("blue", SMALL_BLOCK)}
    assert all({"color", "size", "position", "yaw", "level"} <= b.keys() for b in data["blocks"])
