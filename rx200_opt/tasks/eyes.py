"""The controller's eyes: what one camera frame shows of the blocks, without the arm.

:class:`CameraEyes` reads a frame from a :class:`~rx200_opt.perception.Camera` (rendered in MuJoCo, or
a RealSense), removes the arm's own pixels and those of the blocks it carries
(:mod:`~rx200_opt.tasks.self_filter`, from the measured joints and the model), runs the block
detector (:func:`rx200_opt.perception.detect`) on the rest, and keeps the depth's world points for
the obstacle map (:mod:`~rx200_opt.tasks.depth_obstacles`). The result is an :class:`Observation`:
nameless sightings (the belief names the blocks, :mod:`~rx200_opt.tasks.belief`) and the depth.

Frames: world = board frame; the camera's calibration (from the board's AprilTags) is the only
camera pose the controller knows. Lengths [m], angles [rad], times [s].
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np
import numpy.typing as npt

from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK
from rx200_opt.tasks.self_filter import CameraModel, SelfFilter

if TYPE_CHECKING:
    from rx200_opt.perception import CameraCalibration
    from rx200_opt.perception.camera import Camera
    from rx200_opt.perception.detection import Observation as Detected
    from rx200_opt.robot import Robot

#: A camera ray that reaches this far beyond a believed block's top saw no block there [m].
SEE_PAST = 0.010

#: A top face that comes this close to the self-filter's mask may be cut by it [m]: the detector
#: closes gaps of 2 mm, and a face's outline runs half a pixel (0.5 mm at 1 m) inside its edge.
CLIP_MARGIN = 0.004

#: A detected block's bottom this close to the board or to a detected top under it stands on it [m]
#: (the detector's size tolerance).
SUPPORT_TOLERANCE = 0.006

#: A pixel beside a face this much higher than the face's top stands in front of it [m]: three
#: times the depth noise at 1 m.
HIGHER = 0.008

#: This many such pixels beside a face hide part of it (fewer are the depth's noise and edges).
HIGHER_PIXELS = 12

#: Every this many pixels of the depth image go into the obstacle map, in both directions: a
#: pixel covers about 1 mm of the board at 1 m, the map's cells are 5 mm.
POINT_STRIDE = 2


@dataclass(frozen=True)
class Sighting:
    """One block seen in a frame (nameless: the belief names it).

    Attributes:
        color: Its colour name.
        size: Its size class's side [m] (:data:`~rx200_opt.scene.LARGE_BLOCK` or ``SMALL_BLOCK``).
        position: Its centre in the world frame (3,) [m].
        yaw: Its yaw, reduced to [-pi/4, pi/4) [rad].
        level: Its stack level (0 on the board).
    """

    color: str
    size: float
    position: np.ndarray
    yaw: float
    level: int = 0


@dataclass
class Observation:
    """What one frame showed.

    Attributes:
        sightings: The blocks seen.
        points: World points (N, 3) [m] of the depth outside the self-filter's mask (every
            :data:`POINT_STRIDE`-th pixel).
        camera: The calibrated camera the frame was taken with (None: no depth to consult).
        depth: The depth image (H, W) [m], 0 where there is no return.
        mask: The self-filter's mask (H, W).
        problems: What the detector could not resolve, each with where and why.
    """

    sightings: list[Sighting]
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    camera: CameraModel | None = None
    depth: np.ndarray | None = None
    mask: np.ndarray | None = None
    problems: list[str] = field(default_factory=list)

    def sees_past(self, point: npt.ArrayLike, tol: float = SEE_PAST) -> bool | None:
        """Whether the camera's ray through ``point`` (3,) [m] reached farther than it by ``tol``.

        Returns:
            True: nothing is at ``point`` (the camera saw past it); False: something is there or in
            front of it; None: the frame cannot tell (out of view, masked, no return).
        """
        if self.camera is None or self.depth is None:
            return None
        uv, z = self.camera.project(point)
        u, v = round(float(uv[0, 0])), round(float(uv[0, 1]))
        h, w = self.depth.shape
        if not (0 <= u < w and 0 <= v < h) or z[0] <= 0:
            return None
        if self.mask is not None and self.mask[v, u]:
            return None
        d = float(self.depth[v, u])
        if d <= 0:
            return None
        return d > float(z[0]) + tol


#: The block sizes the tasks use [m].
SIZES = (SMALL_BLOCK, LARGE_BLOCK)


def size_class(size: float) -> float:
    """The nearer of the two block sizes the tasks use to a measured side ``size`` [m]."""
    return min(SIZES, key=lambda s: abs(size - s))


def camera_model(frame, calibration) -> CameraModel:
    """The pinhole model of a frame's intrinsics and a calibration's extrinsic."""
    K = np.asarray(frame.intrinsics.K, dtype=float)
    return CameraModel(K, np.asarray(calibration.T_camera_world, dtype=float), tuple(frame.depth.shape))


class CameraEyes:
    """A camera, its calibration, the self-filter and the detector, read as one frame at a time.

    Args:
        camera: Anything with ``read() -> Frame``.
        calibration: The camera's :class:`~rx200_opt.perception.CameraCalibration` (its extrinsic
            from the board's tags).
        robot: The arm (for the self-filter).
        observe: The detector, ``observe(frame, calibration, mask=...)`` giving the detections and
            what it could not resolve (:func:`rx200_opt.perception.observe` when None).

    Attributes:
        frames: Frames read so far.
        wall_time: Wall-clock time of reading, filtering and detecting them [s].
        cpu_time: The process's processor time for them (the renderer's threads included) [s].
        log: Every frame's sightings, in order.
    """

    kind = "camera"

    def __init__(
        self,
        camera: Camera,
        calibration: CameraCalibration,
        robot: Robot,
        observe: Callable[..., Detected] | None = None,
    ) -> None:
        if observe is None:
            from rx200_opt.perception import observe as observe_frame

            observe = observe_frame
        self.camera, self.calibration, self._observe = camera, calibration, observe
        self.filter = SelfFilter(robot)
        self.frames = 0
        self.wall_time = 0.0
        self.cpu_time = 0.0
        self.log: list[list[Sighting]] = []

    def look(self, q: npt.ArrayLike, carried: Iterable[tuple[float, np.ndarray]] = ()) -> Observation:
        """Read a frame with the arm at ``q`` (5,) [rad] carrying ``carried`` (side [m], pose (4, 4)) cubes."""
        t0, c0 = time.perf_counter(), time.process_time()
        frame = self.camera.read()
        cam = camera_model(frame, self.calibration)
        mask = self.filter.mask(q, cam, carried)
        seen = self._observe(frame, self.calibration, mask=mask)
        problems = [str(e) for e in seen.unresolved]
        sightings = []
        for d in seen.detections:
            if part_of_larger(d, seen.detections, cam, mask, frame.depth):
                problems.append(f"a {d.color} face at {np.round(d.position, 3).tolist()} m stands on nothing seen "
                                "beside the mask or something higher: part of a larger face, left out")  # fmt: skip
            else:
                sightings.append(_sighting(d))
        depth = np.where(mask, 0.0, frame.depth).astype(np.float32)
        P = _strided_points(cam, depth).reshape(-1, 3)
        P = P[np.isfinite(P).all(axis=1)]
        self.frames += 1
        self.log.append(sightings)
        self.wall_time += time.perf_counter() - t0
        self.cpu_time += time.process_time() - c0
        return Observation(sightings, P, cam, depth, mask, problems)

    def close(self) -> None:
        """Let the camera go (its renderer's context)."""
        close = getattr(self.camera, "close", None)
        if close is not None:
            close()


def part_of_larger(detection, others, camera: CameraModel, mask: np.ndarray, depth: np.ndarray) -> bool:
    """Whether a detection is more likely the visible part of a larger block's face than a block.

    A face cut by the self-filter's mask, or hidden in part by something higher, looks smaller than
    it is, never larger (:func:`clipped`): a part of a large block's top face is taken for a small
    block whose bottom floats above the board. A detection of a smaller size than the largest whose
    bottom is neither on the board nor on the top of another detection under it (within
    :data:`SUPPORT_TOLERANCE`), and that may be cut, is one.
    """
    size = size_class(float(detection.size))
    if size >= max(SIZES):
        return False
    bottom = float(detection.top) - size
    if bottom < SUPPORT_TOLERANCE:
        return False
    xy = np.asarray(detection.position, dtype=float)[:2]
    for o in others:
        if o is not detection and abs(float(o.top) - bottom) < SUPPORT_TOLERANCE:
            if float(np.linalg.norm(np.asarray(o.position, dtype=float)[:2] - xy)) < float(o.size) / 2:
                return False
    return clipped(detection, camera, mask, depth)


def clipped(
    detection, camera: CameraModel, mask: np.ndarray, depth: np.ndarray | None = None, margin: float = CLIP_MARGIN
) -> bool:
    """Whether a detection's top face may be cut: grown by ``margin`` [m], it meets the mask or something higher.

    The self-filter's mask (H, W) cuts whatever it covers out of the frame, and whatever stands higher
    than the face beside it in the image (the arm, a taller block) hides part of it: a face there may
    be the visible part of a larger face, and the detector, which sees only that part, may take it for
    a smaller block. With ``depth`` (H, W) [m], a pixel of the band around the face whose depth is
    :data:`HIGHER` above the face's top counts as something higher.
    """
    corners = np.asarray(detection.corners, dtype=float)
    centre = corners.mean(axis=0)
    grown = corners + margin * np.sign(corners - centre)
    uv, z = camera.project(np.column_stack([grown, np.full(len(grown), detection.top)]))
    if (z <= 0).any():
        return True
    poly = np.round(uv).astype(np.int32)
    h, w = mask.shape
    x0, y0 = np.clip(poly.min(axis=0), 0, (w - 1, h - 1))
    x1, y1 = np.clip(poly.max(axis=0) + 1, 1, (w, h))
    if x1 <= x0 or y1 <= y0:
        return False
    band = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
    cv2.fillConvexPoly(band, poly - (x0, y0), 1)
    if (mask[y0:y1, x0:x1] & (band > 0)).any():
        return True
    if depth is None:
        return False
    inner, _ = camera.project(np.column_stack([corners, np.full(len(corners), detection.top)]))
    cv2.fillConvexPoly(band, np.round(inner).astype(np.int32) - (x0, y0), 0)
    vs, us = np.nonzero(band)
    d = depth[vs + y0, us + x0].astype(np.float64)
    keep = d > 0
    if not keep.any():
        return False
    rays = np.column_stack([(us[keep] + x0 - camera.K[0, 2]) / camera.K[0, 0],
                            (vs[keep] + y0 - camera.K[1, 2]) / camera.K[1, 1], np.ones(int(keep.sum()))])  # fmt: skip
    T = np.linalg.inv(camera.T_camera_world)
    heights = (rays * d[keep, None]) @ T[2, :3] + T[2, 3]
    return bool((heights > detection.top + HIGHER).sum() >= HIGHER_PIXELS)


def _strided_points(cam: CameraModel, depth: np.ndarray) -> np.ndarray:
    """World points of every :data:`POINT_STRIDE`-th pixel of ``depth`` (the intrinsics follow the stride)."""
    s = POINT_STRIDE
    K = cam.K.copy()
    K[:2] /= s  # pixel (u, v) of the subsampled grid is pixel (s u, s v) of the image
    sub = CameraModel(K, cam.T_camera_world, depth[::s, ::s].shape)
    return sub.world_points(depth[::s, ::s])


def _sighting(d) -> Sighting:
    """A detector's detection as a sighting (its size snapped to the size class)."""
    return Sighting(
        color=str(d.color),
        size=size_class(float(d.size)),
        position=np.asarray(d.position, dtype=float).copy(),
        yaw=float(d.yaw),
        level=int(getattr(d, "level", 0)),
    )
