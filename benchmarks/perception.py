"""The camera's detector and calibration against the simulator's truth: random scenes at levels 1-3.

Writes ``benchmarks/results/perception.md`` and ``benchmarks/results/perception_overlay.png``.

* **Calibration**: the colour card staged in MuJoCo and photographed with ``--calibrations`` noise seeds;
  each frame calibrated from the board's tags, with and without the depth refinement, against the
  simulator's camera pose (translation [mm], rotation [deg]).
* **Detection**: ``--scenes`` scenes per level (1-3) from :func:`rx200_opt.tasks.scenes.random_scene`
  (task 1's random colours and sizes, 6-12 blocks, any yaw; level 2 spacing down to 50 mm, level 3 some
  blocks stacked), with touching neighbours added at levels 2 and 3 (a block set face to face against
  another, 0.5 mm apart, same yaw). Each is staged (the arm asleep, the blocks settled), rendered with the
  D435-like sensor model (seeded by the scene's seed) and detected with the calibration of the first
  colour-card frame. The truth is the physics' block poses and the segmentation rendering
  (:mod:`rx200_opt.sim.camera_truth`, which shares no code with the detector): a block counts as visible
  when 40 % of its top face shows.
* **Speed**: the detector's processor time per frame (OpenCV held to one thread), the rendering's and the
  sensor model's beside it.

The seeds used while developing the detector (``DEV_SEEDS``), and the scenes of the fresh ranges studied
while developing after they were reported (``DEV_SCENES``), are reported apart from the fresh ones. Each
range of fresh seeds (``--first-seed``, one or more) is reported on its own and pooled.

Usage: ``python benchmarks/perception.py [--scenes 80] [--calibrations 20] [--first-seed 1000 2000 3000]``
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from rx200_opt.bench.provenance import capture, header
from rx200_opt.perception import REFERENCE_BLOCKS, MujocoCamera, calibrate, observe
from rx200_opt.perception.overlay import draw_overlay, save_png
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK, Block, Scene
from rx200_opt.sim.camera_truth import VISIBLE_FRACTION, match, true_blocks
from rx200_opt.sim.staging import stage
from rx200_opt.tasks.scenes import RAINBOW, random_scene

MEASURES = ("benchmarks/perception.py", "rx200_opt/perception", "rx200_opt/sim/camera_truth.py",
            "rx200_opt/sim/staging.py", "rx200_opt/sim/model.py")  # fmt: skip

#: Seeds the detector was developed and tuned on (levels 1-3 each): reported apart.
DEV_SEEDS = tuple(range(0, 20))

#: Scenes (level, seed) of the fresh ranges studied while developing once they had been reported (the
#: detector's mistakes in them were fixed): reported with the development seeds, never as fresh. None
#: now: level 2 seeds 1035, 2016, 2033 and 2057 were studied for a detector change that was reverted
#: (CHANGELOG), so the shipped detector was never changed for them and they count as fresh.
DEV_SCENES: frozenset[tuple[int, int]] = frozenset()

#: The fresh ranges' first seeds by default, in the order they were first run: each range's mistakes were
#: studied only after it had been reported (``DEV_SCENES``), and the last had not been looked at then.
FIRST_SEEDS = (1000, 2000, 3000)

#: Gap between touching blocks [m] (so the physics starts them apart).
TOUCH_GAP = 0.0005

RESULTS = Path(__file__).parent / "results"


# --------------------------------------------------------------------------- scenes
def _corners(x: float, y: float, yaw: float, size: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    h = size / 2
    return np.array([[x + c * a - s * b, y + s * a + c * b] for a, b in ((-h, -h), (h, -h), (h, h), (-h, h))])


def _overlap(p: np.ndarray, q: np.ndarray) -> bool:
    """Whether two convex polygons (4, 2) overlap (separating axis test)."""
    for poly in (p, q):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            n = np.array([-edge[1], edge[0]])
            a, b = p @ n, q @ n
            if a.max() <= b.min() or b.max() <= a.min():
                return False
    return True


def bench_scene(seed: int, level: int) -> Scene:
    """The benchmark's scene for ``seed`` and ``level``: a random task-1 scene, touching neighbours added."""
    rng = np.random.default_rng([seed, level])
    scene = random_scene(seed, int(rng.integers(6, 13)), task=1, level=level)
    if level == 1:
        return scene
    feet = {b.name: _corners(*b.position[:2], b.yaw, b.size) for b in scene if b.position[2] < b.size}
    for k in range(int(rng.integers(1, 3))):
        base = scene.block(sorted(feet)[int(rng.integers(len(feet)))])
        size = LARGE_BLOCK if rng.random() < 0.5 else SMALL_BLOCK
        side = base.yaw + (math.pi / 2) * int(rng.integers(4))
        along = (base.size + size) / 2 + TOUCH_GAP
        slide = rng.uniform(-1, 1) * abs(base.size - size) / 2
        x = base.position[0] + along * math.cos(side) - slide * math.sin(side)
        y = base.position[1] + along * math.sin(side) + slide * math.cos(side)
        foot = _corners(x, y, base.yaw, size)
        if any(_overlap(foot, other) for other in feet.values()) or not scene.board.contains(x, y):
            continue
        color = RAINBOW[int(rng.integers(6))]
        name = f"touch_{k}_{color}"
        scene.add_block(Block(name, (x, y, size / 2), base.yaw, size, color))
        feet[name] = foot
    return scene


# --------------------------------------------------------------------------- runs
@dataclass
class Tally:
    """What one group of scenes gave: matches, false positives, times."""

    visible: int = 0
    found: int = 0
    false_pos: int = 0
    unresolved: int = 0
    color_ok: int = 0
    size_ok: int = 0
    level_ok: int = 0
    xy: list = field(default_factory=list)
    z: list = field(default_factory=list)
    yaw: list = field(default_factory=list)
    per_scene_xy: list = field(default_factory=list)
    detect_time: list = field(default_factory=list)
    render_time: list = field(default_factory=list)
    sensor_time: list = field(default_factory=list)
    misses: list = field(default_factory=list)
    wrong: list = field(default_factory=list)

    def add(self, tag: str, matches, obs, cam, detect_time: float) -> None:
        """Count one scene's matches (``tag`` names the scene in the lists of misses and errors)."""
        self.unresolved += len(obs.unresolved)
        self.detect_time.append(detect_time)
        self.render_time.append(cam.render_time)
        self.sensor_time.append(cam.sensor_time)
        scene_xy = []
        for m in matches:
            if m.truth is None:
                self.false_pos += 1
                self.wrong.append(f"{tag}: false positive {m.detection.color} at {np.round(m.detection.position, 3)}")
                continue
            self.visible += 1
            if m.detection is None:
                self.misses.append(f"{tag}: missed {m.truth.name} (visible {m.truth.visible:.2f})")
                continue
            self.found += 1
            d, t = m.detection, m.truth
            self.color_ok += d.color == t.color
            self.size_ok += d.size == t.size
            self.level_ok += d.level == t.level
            if (d.color, d.size, d.level) != (t.color, t.size, t.level):
                self.wrong.append(f"{tag}: {t.name} seen as {d.color} {d.size} level {d.level} (level {t.level})")
            self.xy.append(m.xy_error)
            self.z.append(m.z_error)
            self.yaw.append(m.yaw_error)
            scene_xy.append(m.xy_error)
        self.per_scene_xy.append(scene_xy)


def run_scene(seed: int, level: int, calib, true_pose, tally: Tally) -> tuple:
    """Stage, photograph, detect and judge one scene; its frame and observation (for the overlay)."""
    scene = bench_scene(seed, level)
    model, data = stage(scene)
    with MujocoCamera(model, data, seed=seed) as cam:
        frame = cam.read()
        truth = true_blocks(model, data, scene, cam.segmentation(), cam.exact_depth(), true_pose, cam.intrinsics.K)
        t0 = time.process_time()
        obs = observe(frame, calib)
        detect_time = time.process_time() - t0
        tally.add(f"level {level} seed {seed}", match(truth, obs.detections), obs, cam, detect_time)
    return frame, obs


def pose_error(T: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Translation [m] and rotation [rad] between two poses (4, 4)."""
    dR = T[:3, :3].T @ T_true[:3, :3]
    return float(np.linalg.norm(T[:3, 3] - T_true[:3, 3])), math.acos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0))


def run_calibrations(n: int):
    """The colour card photographed with ``n`` noise seeds: each calibrated with and without depth.

    Returns:
        The first calibration (for the detection runs), the true pose, and the errors (n, 4): translation
        and rotation with depth refinement, then without [m, rad]; and the calibration times [s].
    """
    model, data = stage(Scene(REFERENCE_BLOCKS))
    errors, times, first, true_pose = [], [], None, None
    for k in range(n):
        with MujocoCamera(model, data, seed=k) as cam:
            true_pose = cam.true_pose()
            frame = cam.read()
            t0 = time.process_time()
            calib = calibrate(frame, blocks=REFERENCE_BLOCKS)
            times.append(time.process_time() - t0)
            pnp = calibrate(frame, refine_depth=False)
            errors.append([*pose_error(calib.T_world_camera, true_pose), *pose_error(pnp.T_world_camera, true_pose)])
            first = first or calib
    return first, true_pose, np.array(errors), times


# --------------------------------------------------------------------------- report
def _boot(values_per_scene: list[list[float]], stat, n: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """``stat`` of the pooled values and its 95 % interval by bootstrap over scenes."""
    pooled = np.concatenate([np.asarray(v, float) for v in values_per_scene if len(v)]) if values_per_scene else []
    if len(pooled) == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    groups = [np.asarray(v, float) for v in values_per_scene if len(v)]
    reps = []
    for _ in range(n):
        pick = rng.integers(len(groups), size=len(groups))
        reps.append(stat(np.concatenate([groups[i] for i in pick])))
    lo, hi = np.percentile(reps, [2.5, 97.5])
    return float(stat(pooled)), float(lo), float(hi)


def _p95(x) -> float:
    return float(np.percentile(x, 95))


def _ms(x: list[float]) -> str:
    return f"{1e3 * statistics.median(x):.1f} / {1e3 * _p95(x):.1f}"


def tally_rows(t: Tally) -> dict[str, str]:
    """The figures of one tally as table cells."""
    rec = t.found / t.visible if t.visible else math.nan
    xy_mean = _boot(t.per_scene_xy, np.mean)
    xy_p95 = _boot(t.per_scene_xy, _p95)
    return {
        "visible blocks": f"{t.visible}",
        "recall": f"{100 * rec:.2f} % ({t.found} / {t.visible})",
        "false positives": f"{t.false_pos}",
        "unresolved faces": f"{t.unresolved}",
        "colour correct": f"{100 * t.color_ok / max(t.found, 1):.2f} %",
        "size correct": f"{100 * t.size_ok / max(t.found, 1):.2f} %",
        "stack level correct": f"{100 * t.level_ok / max(t.found, 1):.2f} %",
        "xy error mean [mm]": f"{1e3 * xy_mean[0]:.2f} ({1e3 * xy_mean[1]:.2f}-{1e3 * xy_mean[2]:.2f})",
        "xy error p95 [mm]": f"{1e3 * xy_p95[0]:.2f} ({1e3 * xy_p95[1]:.2f}-{1e3 * xy_p95[2]:.2f})",
        "xy error max [mm]": f"{1e3 * max(t.xy, default=math.nan):.2f}",
        "z error p95 [mm]": f"{1e3 * _p95(np.abs(t.z)):.2f}" if t.z else "-",
        "yaw error p95 [deg]": f"{math.degrees(_p95(t.yaw)):.2f}" if t.yaw else "-",
        "detection median / p95 [ms]": _ms(t.detect_time),
        "rendering median / p95 [ms]": _ms(t.render_time),
        "sensor model median / p95 [ms]": _ms(t.sensor_time),
    }


def _table(columns: dict[str, dict[str, str]]) -> str:
    names = list(columns)
    rows = list(next(iter(columns.values())))
    out = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    out += [f"| {r} | " + " | ".join(columns[n][r] for n in names) + " |" for r in rows]
    return "\n".join(out) + "\n"


def goal_rows(t: Tally, cal_errors: np.ndarray) -> list[tuple[str, str, str, bool]]:
    """(goal, target, measured, met) for the issue's goals, on the fresh scenes."""
    rec = t.found / t.visible
    xy_mean, xy_p95 = float(np.mean(t.xy)), _p95(t.xy)
    z95, yaw95 = _p95(np.abs(t.z)), math.degrees(_p95(t.yaw))
    cal_t, cal_r = 1e3 * float(cal_errors[:, 0].max()), math.degrees(float(cal_errors[:, 1].max()))
    det = 1e3 * statistics.median(t.detect_time)
    return [
        ("recall of visible blocks", ">= 99.5 %", f"{100 * rec:.2f} %", rec >= 0.995),
        ("false positives", "0", f"{t.false_pos}", t.false_pos == 0),
        ("colour correct", "100 %", f"{100 * t.color_ok / t.found:.2f} %", t.color_ok == t.found),
        ("size correct", "100 %", f"{100 * t.size_ok / t.found:.2f} %", t.size_ok == t.found),
        ("xy error mean", "<= 1.0 mm", f"{1e3 * xy_mean:.2f} mm", xy_mean <= 0.001),
        ("xy error p95", "<= 2.0 mm", f"{1e3 * xy_p95:.2f} mm", xy_p95 <= 0.002),
        ("z error p95", "<= 2 mm", f"{1e3 * z95:.2f} mm", z95 <= 0.002),
        ("yaw error p95", "<= 3 deg", f"{yaw95:.2f} deg", yaw95 <= 3.0),
        ("calibration translation (worst frame)", "<= 2 mm", f"{cal_t:.3f} mm", cal_t <= 2.0),
        ("calibration rotation (worst frame)", "<= 0.2 deg", f"{cal_r:.4f} deg", cal_r <= 0.2),
        ("detection per 1280 x 720 frame (median, one core)", "<= 50 ms", f"{det:.1f} ms", det <= 50.0),
    ]


def calibration_section(errors: np.ndarray, times: list[float]) -> str:
    """The calibration's errors with and without the depth refinement, side by side."""
    e = errors.copy()
    e[:, [0, 2]] *= 1e3
    e[:, [1, 3]] = np.degrees(e[:, [1, 3]])
    lines = [
        f"{len(e)} frames of the colour card (noise seeds 0-{len(e) - 1}), each calibrated from the six tags; "
        f"calibration time median {1e3 * statistics.median(times):.0f} ms (tags found at quad_decimate 1, "
        "PnP, the depth refinement and the colour references).\n",
        "| | translation median [mm] | translation max [mm] | rotation median [deg] | rotation max [deg] |",
        "|---|---|---|---|---|",
        f"| corners and depth (the default) | {np.median(e[:, 0]):.3f} | {e[:, 0].max():.3f} | "
        f"{np.median(e[:, 1]):.4f} | {e[:, 1].max():.4f} |",
        f"| corners alone (SQPnP + LM) | {np.median(e[:, 2]):.3f} | {e[:, 2].max():.3f} | "
        f"{np.median(e[:, 3]):.4f} | {e[:, 3].max():.4f} |",
        f"| ratio depth / corners (median) | {np.median(e[:, 0]) / np.median(e[:, 2]):.2f} | | "
        f"{np.median(e[:, 1]) / np.median(e[:, 3]):.2f} | |",
    ]
    return "\n".join(lines) + "\n"


def pooled(tallies) -> Tally:
    """One tally of several (their lists and counts joined)."""
    out = Tally()
    for t in tallies:
        for k, v in vars(t).items():
            setattr(out, k, getattr(out, k) + v)
    return out


def _seed_range(first: int, n: int) -> str:
    return f"seeds {first}-{first + n - 1}"


def _dev_name() -> str:
    return ", ".join(f"level {lv} seed {sd}" for lv, sd in sorted(DEV_SCENES)) or "none"


def goals_section(fresh: dict[int, dict[int, Tally]], errors: np.ndarray, n: int) -> str:
    """The goals table: each fresh range's figures and the pooled ones, judged on the pool."""
    ranges = {first: pooled(levels.values()) for first, levels in fresh.items()}
    rows = {first: goal_rows(t, errors) for first, t in ranges.items()}
    pool = goal_rows(pooled(ranges.values()), errors)
    heads = [_seed_range(first, n) for first in ranges]
    text = "| goal | target | " + " | ".join(heads) + " | all fresh | met |\n"
    text += "|---|---|" + "---|" * (len(heads) + 2) + "\n"
    for i, (g, tgt, m, ok) in enumerate(pool):
        cells = " | ".join(r[i][2] for r in rows.values())
        text += f"| {g} | {tgt} | {cells} | {m} | {'yes' if ok else '**no**'} |\n"
    return text


def write_report(run, fresh: dict[int, dict[int, Tally]], dev: dict[int, Tally], studied: Tally, cal, args) -> str:
    """The results file's text."""
    errors, times = cal
    ranges = " and ".join(_seed_range(first, args.scenes) for first in fresh)
    text = header(run) + "# Perception: the block detector and the tag calibration against the simulator's truth\n\n"
    text += (f"Fresh scenes: {ranges} at each of levels 1, 2, 3 ({3 * args.scenes * len(fresh)} scenes, less the "
             f"studied ones); development seeds {DEV_SEEDS[0]}-{DEV_SEEDS[-1]} at each level, and the fresh "
             f"scenes studied while developing after they were reported ({_dev_name()}), reported apart below. "
             f"A block is visible when {100 * VISIBLE_FRACTION:.0f} % of its top face shows in the segmentation "
             "rendering. Times are processor time on one core (OpenCV held to one thread); the machine was "
             "shared with other work (the load above), so the times may be re-measured on a quiet "
             "machine.\n\n")  # fmt: skip
    text += "## Goals (fresh scenes, levels 1-3 pooled)\n\n" + goals_section(fresh, errors, args.scenes)
    by_level = {lv: pooled(levels[lv] for levels in fresh.values()) for lv in (1, 2, 3)}
    text += "\n## Fresh scenes by level, all ranges (95 % intervals by bootstrap over scenes)\n\n"
    cols = {f"level {k}": tally_rows(t) for k, t in by_level.items()}
    cols |= {_seed_range(first, args.scenes): tally_rows(pooled(lv.values())) for first, lv in fresh.items()}
    text += _table(cols | {"all": tally_rows(pooled(by_level.values()))})
    if any(t.detect_time for t in dev.values()):
        text += "\n## Development scenes (the detector was tuned on these)\n\n"
        cols = {f"seeds {DEV_SEEDS[0]}-{DEV_SEEDS[-1]}, level {k}": tally_rows(t) for k, t in dev.items()}
        if studied.detect_time:
            cols[f"studied: {_dev_name()}"] = tally_rows(studied)
        text += _table(cols)
    text += "\n## Calibration against the simulator's camera pose\n\n" + calibration_section(errors, times)
    problems = [p for levels in fresh.values() for t in levels.values() for p in t.misses + t.wrong]
    text += f"\n## Fresh scenes' misses and errors ({len(problems)})\n\n"
    text += "".join(f"- {p}\n" for p in problems[:40]) or "none\n"
    problems = [p for t in (*dev.values(), studied) for p in t.misses + t.wrong]
    text += f"\n## Development scenes' misses and errors ({len(problems)})\n\n"
    text += "".join(f"- {p}\n" for p in problems[:40]) or "none\n"
    text += "\n" + CAVEATS
    return text


CAVEATS = """## Where the comparison still favours the detector

- The scene is simulated: MuJoCo's lighting (one directional light with shadows and a headlight), flat
  colours and no specular glare; the colour card is seen in the same light as the scenes.
- The sensor model's depth noise is independent per pixel (a real matcher's window correlates neighbours),
  and colour and depth are exactly aligned (``rs.align`` resamples a real camera's edges).
- The camera's intrinsics are known exactly (a real camera reports factory intrinsics, and the lens's
  distortion is modelled as none here).
- The blocks are perfect cubes of the two known sizes and colours; the truth counts a block only when 40 %
  of its top face shows, so a block almost hidden by its neighbours is not asked for.
"""


def run_scenes(args, calib, true_pose):
    """Every scene of the run: the fresh ranges', the development seeds' and the studied scenes' tallies.

    Returns:
        The fresh tallies by first seed and level, the development seeds' by level, the studied scenes'
        (:data:`DEV_SCENES` within the fresh ranges), and the frame and observation of the overlay.
    """
    dev = {level: Tally() for level in (1, 2, 3)}
    fresh = {first: {level: Tally() for level in (1, 2, 3)} for first in args.first_seed}
    studied, shown = Tally(), None
    for level in (1, 2, 3):
        for seed in () if args.no_dev else DEV_SEEDS:
            run_scene(seed, level, calib, true_pose, dev[level])
        for first in args.first_seed:
            for seed in range(first, first + args.scenes):
                tally = studied if (level, seed) in DEV_SCENES else fresh[first][level]
                frame, obs = run_scene(seed, level, calib, true_pose, tally)
                if level == 3 and shown is None:
                    shown = (frame, obs)
            t = fresh[first][level]
            print(f"level {level}, first seed {first}: {t.found} / {t.visible} found, {t.false_pos} false")
    return fresh, dev, studied, shown


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", type=int, default=80, help="fresh scenes per level and range (default 80)")
    p.add_argument("--calibrations", type=int, default=20, help="colour-card frames calibrated (default 20)")
    p.add_argument("--first-seed", type=int, nargs="+", default=list(FIRST_SEEDS),
                   help="first seed of each fresh range, each of --scenes seeds (default 1000 2000 3000, in "
                        "the order they were first run; see FIRST_SEEDS)")  # fmt: skip
    p.add_argument("--no-dev", action="store_true", help="skip the development seeds")
    args = p.parse_args(argv)
    run = capture(MEASURES)
    cv2.setNumThreads(1)
    calib, true_pose, errors, times = run_calibrations(args.calibrations)
    fresh, dev, studied, shown = run_scenes(args, calib, true_pose)
    RESULTS.mkdir(exist_ok=True)
    save_png(RESULTS / "perception_overlay.png", draw_overlay(shown[0], calib, shown[1]))
    text = write_report(run, fresh, dev, studied, (errors, times), args)
    (RESULTS / "perception.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
