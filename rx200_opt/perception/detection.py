"""The block detector: blocks from an RGB-D frame and a calibration, every threshold in millimetres.

The pipeline armlab teams use, per frame:

1. **Height map**: every depth pixel to its height above the board, through the calibration
   (``z = depth * (R_wc[2] . ray) + t_wc[2]``, one multiply-add per pixel with the rays cached).
2. **Components**: the pixels more than :attr:`DetectorConfig.min_height` above the board (and not in the
   caller's ``mask``, e.g. the arm's pixels from a self-filter), closed over gaps of
   :attr:`DetectorConfig.gap` and split into connected components.
3. **Top faces**: in each component the heights at which many pixels lie (a histogram's peaks, top first)
   are the top faces; a face is the pixels within :attr:`DetectorConfig.height_tolerance` of its height,
   split by colour (the nearest reference of each pixel), so touching blocks of different colours part.
4. **Outline**: the face is sharpened in colour (L*a*b*): pixels next to it of the face's colour join it, so
   the outline follows the colour edge, which the depth's holes and noise blur. The outline's pixels go to
   the world on the face's plane (rays meet z = face height: no depth noise), and ``cv2.minAreaRect`` gives
   the centre, the side and the yaw. A block under another one adds the footprint of the one above.
5. **Classes**: the side picks the size class (the nearest of :attr:`DetectorConfig.sizes`), the face's
   median colour the nearest reference, the height below the face the stack level.

Whatever is above the board and explained by no block (the arm, a post, a block lying on its side) is
returned as an :class:`Obstacle`; a face of a block's colour that fits no block is named in a
:class:`~rx200_opt.errors.PerceptionError` (where and why).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from itertools import combinations_with_replacement
from typing import ClassVar

import cv2
import numpy as np
import numpy.typing as npt

from rx200_opt.errors import FrameError, InputError, PerceptionError
from rx200_opt.perception.calibration import CameraCalibration
from rx200_opt.perception.colors import chromaticity, color_distance, lab_chromaticity, nearest_color, to_lab
from rx200_opt.perception.frame import Frame
from rx200_opt.perception.projection import pixel_rays, project, rays_to_plane
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK


@dataclass(frozen=True)
class DetectorConfig:
    """The detector's thresholds, all in metres (or mm^2 / colour units where said); none in pixels.

    Attributes:
        sizes: The block sides the detector knows [m].
        min_height: Pixels higher than this above the board are candidates [m].
        max_height: Pixels higher than this are ignored (nothing on the board is that tall) [m].
        height_tolerance: Half-width of a top face's height slice [m] (about 3 x the depth noise at 1 m).
        size_tolerance: A face's side may differ from its class by this much [m].
        gap: Holes narrower than this in the candidate mask are closed [m].
        min_face_area: Least area of a top face (or the visible part of one under another block) [m^2].
        color_threshold: Largest chromaticity distance (:func:`~rx200_opt.perception.colors.chromaticity`) from
            a block colour's reference for a pixel or a face to be of that colour.
        edge_color: Largest L*a*b* distance (CIE76) from a face's own median colour for a pixel to join its outline
            (a side face of the same block differs in lightness: it is lit at another angle).
        sharpen: How far outside the depth's face the colour may move the outline [m].
    """

    sizes: tuple[float, ...] = (SMALL_BLOCK, LARGE_BLOCK)
    min_height: float = 0.010
    max_height: float = 0.300
    height_tolerance: float = 0.006
    size_tolerance: float = 0.006
    gap: float = 0.002
    min_face_area: float = 150e-6
    color_threshold: float = 0.12
    edge_color: float = 10.0
    sharpen: float = 0.004

    def __post_init__(self) -> None:
        for name in ("min_height", "max_height", "height_tolerance", "size_tolerance", "gap", "min_face_area",
                     "color_threshold", "edge_color", "sharpen"):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise InputError(f"DetectorConfig.{name} must be a finite number >= 0, got {v!r}")
        if not self.sizes or any(not (0.005 <= s <= 0.2) for s in self.sizes):
            raise InputError(f"DetectorConfig.sizes must be block sides in 0.005..0.2 m, got {self.sizes!r}")


@dataclass(frozen=True, eq=False)
class Detection:
    """One block seen from above.

    Attributes:
        color: Its colour name (the nearest reference of the calibration).
        size: Its size class: the side [m] of the nearest known block size.
        position: Its centre in the world frame (3,) [m] (the top face's centre, half a side down).
        yaw: Its yaw, modulo 90 degrees, in [-pi/4, pi/4) [rad].
        level: Its stack level: 1 on the board, 2 on one block, and so on.
        position_sigma: Standard deviation of the position (3,) [m], from the fit's residuals.
        yaw_sigma: Standard deviation of the yaw [rad], from the fit's residuals.
        side: The measured side of the top face [m] (mean of the rectangle's two sides).
        color_distance: Chromaticity distance of the face's colour from its reference.
        corners: The top face's corners in the world (4, 2) x, y [m].
        pixels: The face's pixel count.
    """

    color: str
    size: float
    position: np.ndarray
    yaw: float
    level: int
    position_sigma: np.ndarray = field(repr=False)
    yaw_sigma: float = field(repr=False)
    side: float = field(repr=False)
    color_distance: float = field(repr=False)
    corners: np.ndarray = field(repr=False)
    pixels: int = field(repr=False)

    @property
    def top(self) -> float:
        """Height of the top face [m]."""
        return float(self.position[2] + self.size / 2)

    def to_dict(self) -> dict:
        """``{color, size, position, yaw, level, sigma}`` in metres and radians (the ``camera --json`` shape)."""
        return {
            "color": self.color,
            "size": self.size,
            "position": [float(v) for v in self.position],
            "yaw": float(self.yaw),
            "level": int(self.level),
            "position_sigma": [float(v) for v in self.position_sigma],
            "yaw_sigma": float(self.yaw_sigma),
        }


@dataclass(frozen=True, eq=False)
class Obstacle:
    """Something above the board that no detection explains, as a world-frame box.

    Attributes:
        lower: The box's lower corner (x, y, 0) [m].
        upper: The box's upper corner (x, y, highest point) [m].
        points: Up to 2000 of its world points (N, 3) [m], evenly subsampled.
    """

    lower: np.ndarray
    upper: np.ndarray
    points: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class Observation:
    """What one frame shows: the blocks, the unexplained obstacles, and the faces that could not be resolved.

    Attributes:
        detections: The blocks, top first within a stack, by position.
        obstacles: What is above the board that no detection explains.
        unresolved: A :class:`~rx200_opt.errors.PerceptionError` per face of a block's colour that fits no block.
        timestamp: The frame's timestamp [s].
    """

    detections: list[Detection]
    obstacles: list[Obstacle]
    unresolved: list[PerceptionError]
    timestamp: float = 0.0


DEFAULT_CONFIG = DetectorConfig()

#: Radius over which the height map is averaged before its slope is taken [m].
SLOPE_RADIUS = 0.002

#: Steepest slope of a top face's surface in the averaged height map [m/m] (a side face is vertical, its
#: averaged slope about the face's height over the averaging width).
FLAT_SLOPE = 0.5

#: Half-width of the window in which a top face's pixels must mostly share its height [m] (a narrow rim of
#: a face around a block on it is level ground by this test, though its averaged slope is not).
FLAT_RADIUS = 0.003

#: Share of a window's pixels within the height tolerance of a face's height for its centre to be level
#: ground of that face (a side face seen at a slant crosses the tolerance in a strip under half as wide).
FLAT_SHARE = 0.7

#: Least share of its rectangle a face fills before it counts as touching blocks not in a row.
MIN_FILL = 0.8

#: Least area of a face's level core (its pixels away from its edges) [m^2].
FLAT_CORE = 30e-6


def flat_radius_px(pixel_size: float, radius: float) -> int:
    """``radius`` [m] in pixels of side ``pixel_size`` [m] (at least one)."""
    return max(1, round(radius / pixel_size))


def detect(
    frame: Frame,
    calibration: CameraCalibration,
    mask: npt.ArrayLike | None = None,
    config: DetectorConfig = DEFAULT_CONFIG,
    strict: bool = True,
) -> list[Detection]:
    """The blocks in ``frame`` (see the module docstring for the pipeline).

    Args:
        frame: The RGB-D frame.
        calibration: The camera's calibration, with colour references.
        mask: Pixels to ignore (H, W) bool, e.g. the arm's from a self-filter; None for none.
        config: The thresholds.
        strict: Raise on a face that cannot be resolved (otherwise :func:`observe` lists them).

    Returns:
        The detections.

    Raises:
        FrameError: A frame of the wrong type, or a mask or calibration that does not fit it.
        PerceptionError: Depth all zero, no colour references, or (``strict``) a face of a block's colour that
            fits no block: the message says where and why.
    """
    obs = observe(frame, calibration, mask, config)
    if strict and obs.unresolved:
        raise obs.unresolved[0]
    return obs.detections


def observe(
    frame: Frame,
    calibration: CameraCalibration,
    mask: npt.ArrayLike | None = None,
    config: DetectorConfig = DEFAULT_CONFIG,
) -> Observation:
    """The blocks, the unexplained obstacles and the unresolved faces in ``frame`` (see :func:`detect`)."""
    ignore = _check_inputs(frame, calibration, mask)
    view = _HeightMap(frame, calibration)
    candidates = view.valid & (view.height > config.min_height) & (view.height < config.max_height)
    if ignore is not None:
        candidates &= ~ignore
    gap_px = max(1, round(config.gap / view.pixel_size))
    closed = cv2.morphologyEx(candidates.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((gap_px + 1, gap_px + 1), np.uint8))
    if ignore is not None:
        closed[ignore] = 0
    n, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    detections: list[Detection] = []
    obstacles: list[Obstacle] = []
    unresolved: list[PerceptionError] = []
    min_px = config.min_face_area / view.pixel_size**2
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        if area < min_px:
            continue
        comp = _Component(view, labels, k, (slice(y, y + h), slice(x, x + w)), candidates)
        found, left, bad = comp.resolve(calibration, config)
        detections += found
        unresolved += bad
        if left is not None:
            obstacles.append(left)
    detections.sort(key=lambda d: (round(float(d.position[0]), 3), round(float(d.position[1]), 3), -d.level))
    return Observation(detections, obstacles, unresolved, frame.timestamp)


def _check_inputs(frame: Frame, calibration: CameraCalibration, mask: npt.ArrayLike | None) -> np.ndarray | None:
    if not isinstance(frame, Frame):
        raise FrameError(f"detect takes a Frame, got {type(frame).__name__}")
    if not isinstance(calibration, CameraCalibration):
        raise InputError(f"calibration must be a CameraCalibration, got {type(calibration).__name__}")
    if calibration.intrinsics.shape != frame.shape:
        raise FrameError(
            f"the calibration is for {calibration.intrinsics.width} x {calibration.intrinsics.height} images, "
            f"the frame is {frame.shape[1]} x {frame.shape[0]}: calibrate at this resolution"
        )
    if not calibration.colors:
        raise PerceptionError(
            "the calibration has no colour references: calibrate with the colour card in view "
            "(calibrate(frame, blocks=REFERENCE_BLOCKS))"
        )
    if not (frame.depth > 0).any():
        raise PerceptionError("the frame's depth is all zero (no returns): check the depth stream and its alignment")
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.shape != frame.shape or m.dtype != bool:
        raise FrameError(f"mask must be a bool array of the frame's shape {frame.shape}, got {m.dtype} {m.shape}")
    return m


class _HeightMap:
    """A frame's depth in the world: each pixel's height above the board and its rays (cached per calibration)."""

    _cache: ClassVar[dict[tuple, tuple[np.ndarray, float]]] = {}

    def __init__(self, frame: Frame, calibration: CameraCalibration) -> None:
        self.frame, self.calibration = frame, calibration
        self.T = calibration.T_world_camera
        self.rays = pixel_rays(frame.intrinsics)
        key = (frame.intrinsics, self.T.tobytes())
        if key not in self._cache:
            R = self.T[:3, :3].astype(np.float32)
            a = R[2, 0] * self.rays[..., 0] + R[2, 1] * self.rays[..., 1] + R[2, 2]
            if len(self._cache) > 4:
                self._cache.clear()
            self._cache[key] = (a, float(self.T[2, 3]))
        a, tz = self._cache[key]
        depth = frame.depth
        self.valid = depth > 0
        self.height = depth * a + np.float32(tz)
        #: Side of a pixel on the board [m] (the thresholds in metres become pixels through it).
        self.pixel_size = float(np.median(depth[::8, ::8][self.valid[::8, ::8]])) / frame.intrinsics.fx
        #: The colour references' chromaticities (n, 2), in the calibration's order.
        self.chroma_refs = np.stack([lab_chromaticity(v) for v in calibration.colors.values()])

    def lab(self, roi: tuple[slice, slice]) -> np.ndarray:
        """The frame's L*a*b* colours in ``roi``."""
        return to_lab(self.frame.rgb[roi])


class _Component:
    """One connected component of the candidate pixels: its faces, blocks and what is left."""

    def __init__(self, view: _HeightMap, labels: np.ndarray, k: int, box: tuple[slice, slice], candidates):
        pad = 4
        ys, xs = box
        h, w = labels.shape
        self.roi = (
            slice(max(ys.start - pad, 0), min(ys.stop + pad, h)),
            slice(max(xs.start - pad, 0), min(xs.stop + pad, w)),
        )
        self.view = view
        self.offset = np.array([self.roi[1].start, self.roi[0].start])
        self.mask = (labels[self.roi] == k) & candidates[self.roi]
        self.height = view.height[self.roi]
        self.valid = view.valid[self.roi]
        self._lab: np.ndarray | None = None
        self.chroma = chromaticity(view.frame.rgb[self.roi])
        self._nearest: np.ndarray | None = None
        self._candidates: np.ndarray | None = None
        self._others = np.zeros(self.mask.shape, dtype=bool)
        r = flat_radius_px(view.pixel_size, SLOPE_RADIUS)
        self._sloped_flat = self._flat(r, FLAT_SLOPE)
        self._near_sloped_flat = (
            cv2.dilate(self._sloped_flat.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
        )

    @property
    def lab(self) -> np.ndarray:
        """The ROI's L*a*b* colours (computed on first use: only components with faces need them)."""
        if self._lab is None:
            self._lab = self.view.lab(self.roi)
        return self._lab

    def resolve(self, calibration: CameraCalibration, config: DetectorConfig):
        """The component's detections, its unexplained rest (or None) and its unresolved faces."""
        found: list[Detection] = []
        bad: list[PerceptionError] = []
        explained = np.zeros_like(self.mask)
        for level in self._levels(config):
            faces = self._faces(level, calibration, config)
            at_level = np.logical_or.reduce(faces) if faces else None
            for face in faces:
                self._others = at_level & ~face  # the outline does not grow over a neighbour's face
                dets, err = self._fit(face, level, found, calibration, config)
                for det in dets:
                    found.append(det)
                    explained |= self._footprint_pixels(det, config)
                if err is not None:
                    bad.append(err)
        # stack levels bottom up, each block on the one whose top its bottom meets
        done: list[Detection] = []
        for det in sorted(found, key=lambda d: d.top):
            done.append(replace(det, level=_stack_level(det.top - det.size, done, config)))
        return done, self._rest(explained, config), bad

    def _levels(self, config: DetectorConfig) -> list[float]:
        """Heights of the component's top faces [m], highest first.

        The peaks of its height histogram (1 mm bins smoothed over 5 mm, as the depth's quantisation splits
        one face's heights into several bumps), each the highest within a tolerance either side and a
        tolerance from the others, with a face's area within a tolerance of it.
        """
        hs = self.height[self.mask & self.valid]
        if hs.size == 0:
            return []
        step = 0.001
        edges = np.arange(config.min_height, float(hs.max()) + 2 * step, step)
        hist, _ = np.histogram(hs, bins=edges)
        width = max(1, round(config.height_tolerance / step))
        mass = np.convolve(hist, np.ones(2 * width + 1), mode="same")
        smooth = np.convolve(hist, np.ones(5), mode="same")  # over the depth's quantisation steps
        padded = np.pad(smooth, width, constant_values=-1)
        peak = smooth >= np.max(np.lib.stride_tricks.sliding_window_view(padded, 2 * width + 1), axis=1)
        min_px = config.min_face_area / self.view.pixel_size**2
        levels: list[float] = []
        for i in np.argsort(-mass):
            if mass[i] < min_px:
                break
            if not peak[i]:
                continue
            level = float(np.median(hs[np.abs(hs - (edges[i] + step / 2)) < config.height_tolerance]))
            if all(abs(level - other) >= config.height_tolerance for other in levels):
                levels.append(level)
        return sorted(levels, reverse=True)

    def _faces(self, level: float, calibration: CameraCalibration, config: DetectorConfig) -> list[np.ndarray]:
        """The face masks at ``level`` in the ROI: the height slice split by each pixel's nearest colour.

        Pieces of one colour that something higher separates (the corners of a face around a turned block
        on it) join through the higher pixels into one face. A face must hold a level core (:data:`FLAT_CORE`):
        a side face seen at a slant crosses the slice's heights but is nowhere level.
        """
        min_px = config.min_face_area / self.view.pixel_size**2
        min_core = FLAT_CORE / self.view.pixel_size**2
        if self._nearest is None:
            refs = self.view.chroma_refs
            d2 = (self.chroma[..., 0:1] - refs[:, 0]) ** 2 + (self.chroma[..., 1:2] - refs[:, 1]) ** 2  # (h, w, n)
            nearest = np.argmin(d2, axis=2).astype(np.int32)
            nearest[np.min(d2, axis=2) > config.color_threshold**2] = -1  # no block's colour: left to the obstacles
            self._nearest = nearest
            self._candidates = self.mask & self.valid & (nearest >= 0)
        band = self.mask & self.valid & (np.abs(self.height - level) < config.height_tolerance)
        if (band & self._candidates).sum() < min_px:
            return []
        # the band's pixels of a block's colour on or next to level ground at this height (a side face seen
        # at a slant crosses the band in a thin strip, nowhere level ground)
        r = flat_radius_px(self.view.pixel_size, FLAT_RADIUS)
        plateau = cv2.blur(band.astype(np.float32), (2 * r + 1, 2 * r + 1)) >= FLAT_SHARE
        near = self._near_sloped_flat | plateau
        flat = self._sloped_flat | plateau
        sl = band & self._candidates & near
        if sl.sum() < min_px:
            return []
        higher = self._higher(level, config)
        faces = []
        for ci in np.unique(self._nearest[sl]):
            part = sl & (self._nearest == ci)
            if part.sum() < min_px:
                continue
            joined = cv2.dilate((part | higher).astype(np.uint8), np.ones((3, 3), np.uint8))  # over a side's rim
            n, lab_img = cv2.connectedComponents(joined, connectivity=8)
            counts = np.bincount(lab_img[part], minlength=n)
            level_counts = np.bincount(lab_img[part & flat], minlength=n)
            # a face has a level core (a side face seen at a slant has the slice's height but no level pixels)
            faces += [part & (lab_img == j) for j in range(1, n) if counts[j] >= min_px and level_counts[j] >= min_core]
        return faces

    def _flat(self, radius_px: int, slope: float) -> np.ndarray:
        """The ROI's pixels on a level surface.

        The height map, averaged over ``radius_px`` (no-return pixels left out), rises less than ``slope``
        metres per metre across the board there. Side faces are steep.
        """
        k = (2 * radius_px + 1, 2 * radius_px + 1)
        w = cv2.blur(self.valid.astype(np.float32), k)
        h = cv2.blur(np.where(self.valid, self.height, 0.0).astype(np.float32), k) / np.maximum(w, 1e-6)
        gx, gy = cv2.Sobel(h, cv2.CV_32F, 1, 0, ksize=3) / 8.0, cv2.Sobel(h, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        return np.hypot(gx, gy) < slope * self.view.pixel_size

    def _higher(self, level: float, config: DetectorConfig) -> np.ndarray:
        """The ROI's pixels above the slice at ``level``.

        A block on it, or a taller neighbour hiding part of it from the camera (the slice's own noise beyond
        it is scattered pixels, which an opening removes).
        """
        higher = self.mask & self.valid & (self.height > level + config.height_tolerance)
        return cv2.morphologyEx(higher.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0

    def _sharpen(self, face: np.ndarray, level: float, config: DetectorConfig) -> tuple[np.ndarray, np.ndarray]:
        """The face grown over neighbouring pixels of its colour (the colour edge), and its median L*a*b*."""
        core = cv2.erode(face.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        color = np.median(self.lab[core if core.sum() >= 4 else face], axis=0)
        r = max(1, round(config.sharpen / self.view.pixel_size))
        near = cv2.dilate(face.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
        same = color_distance(self.lab, color) < config.edge_color
        below = self.valid & (self.height < level - config.height_tolerance)
        grown = face | (near & same & ~below & ~self._others)  # not over a neighbour's face
        # keep the parts holding the face (colour of the face's kind elsewhere in the ROI is not the face)
        n, lab_img = cv2.connectedComponents(grown.astype(np.uint8), connectivity=4)
        holds = np.bincount(lab_img[face], minlength=n) > 0
        holds[0] = False
        grown = holds[lab_img]
        return grown, color

    def _outline(
        self, face: np.ndarray, level: float, config: DetectorConfig, beside: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """The face's outline on its plane (N, 2) world x, y [m], its grown mask, and whether it is occluded.

        Outline pixels next to something higher (a block on top, a taller neighbour) or next to ``beside`` (a
        touching block of the same face) are not the face's edges: they are dropped, and the face counts as
        occluded. A face given with ``beside`` is used as it is (it was sharpened whole).
        """
        grown = face if beside is not None else self._sharpen(face, level, config)[0]
        contours, _ = cv2.findContours(grown.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        pix = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.intp)  # (x, y) pixel indices
        higher = self._higher(level, config) if beside is None else self._higher(level, config) | beside
        occluded = False
        if higher.sum() * self.view.pixel_size**2 >= config.min_face_area:
            r = max(1, round(config.gap / self.view.pixel_size))
            near_higher = cv2.dilate(higher.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
            inner = near_higher[pix[:, 1], pix[:, 0]]
            occluded = bool(inner.any())
            if (~inner).sum() >= 8:
                pix = pix[~inner]
        xy = rays_to_plane(pix.astype(np.float64) + self.offset, level, self.view.T, self.view.frame.intrinsics)
        return xy, grown, occluded

    def _fit(self, face, level, found, calibration, config) -> tuple[list[Detection], PerceptionError | None]:
        """The detections of one face (several for touching blocks of one colour), or why there are none."""
        xy, grown, occluded = self._outline(face, level, config)
        name, cdist = nearest_color(np.median(self.chroma[face], axis=0), calibration.colors, self.view.chroma_refs)
        if cdist > config.color_threshold:
            return [], None  # not a block's colour: left to the obstacles
        rect = _min_rect(xy)
        if occluded:
            rect = self._occluded_square(xy, rect, level, found, config)
        elif grown.sum() * self.view.pixel_size**2 < MIN_FILL * rect[2] * rect[3]:
            parts = self._touching_parts(grown, config)
            if len(parts) > 1:  # touching blocks of one colour, not in a row: each part on its own
                return self._fit_parts(parts, face, level, found, name, cdist, config), None
        rects = _split(rect, config)
        if not rects:
            cx, cy, w, h, _ = rect
            sizes = ", ".join(f"{s * 1000:.0f}" for s in config.sizes)
            return [], PerceptionError(
                f"cannot resolve a block at ({cx:.3f}, {cy:.3f}, {level:.3f}) m: a {name} face {w * 1000:.0f} x "
                f"{h * 1000:.0f} mm fits no block size ({sizes} mm, +-{config.size_tolerance * 1000:.0f} mm) nor "
                "a row of them",
                (cx, cy, level),
            )
        resid = _edge_residuals(xy, rect)
        sigma_xy = max(float(np.sqrt(np.mean(resid**2)) / math.sqrt(max(len(xy) / 4.0, 1.0))), 1e-4)
        hs = self.height[face & self.valid]
        sigma_z = max(float(np.std(hs) / math.sqrt(max(hs.size, 1))), 1e-4)
        out = []
        for (cx, cy, w, h, angle), size in rects:
            out.append(Detection(
                color=name, size=size, position=np.array([cx, cy, level - size / 2]),
                yaw=float((angle + math.pi / 4) % (math.pi / 2) - math.pi / 4), level=1,
                position_sigma=np.array([sigma_xy, sigma_xy, sigma_z]), yaw_sigma=float(sigma_xy / (size / 2)),
                side=0.5 * (w + h), color_distance=cdist,
                corners=cv2.boxPoints(((cx, cy), (w, h), math.degrees(angle))).astype(float),
                pixels=int(face.sum()) // len(rects),
            ))  # fmt: skip
        return out, None

    def _touching_parts(self, grown: np.ndarray, config: DetectorConfig) -> list[np.ndarray]:
        """A face that is no rectangle, split into the blocks it holds.

        A watershed on the colour image from the peaks of the face's distance transform (each block's middle).
        """
        dist = cv2.distanceTransform(grown.astype(np.uint8), cv2.DIST_L2, 3)
        r = max(1, round(0.35 * min(config.sizes) / self.view.pixel_size))
        peaks = (dist >= cv2.dilate(dist, np.ones((2 * r + 1, 2 * r + 1), np.uint8))) & (dist > 0.6 * r)
        n, markers = cv2.connectedComponents(peaks.astype(np.uint8), connectivity=8)
        if n <= 2:
            return [grown]
        markers[~cv2.dilate(grown.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)] = n  # the outside
        bgr = np.ascontiguousarray(self.view.frame.rgb[self.roi][:, :, ::-1])
        labels = cv2.watershed(bgr, markers.astype(np.int32))
        return [grown & (labels == k) for k in range(1, n) if (grown & (labels == k)).any()]

    def _fit_parts(self, parts, face, level, found, name, cdist, config) -> list[Detection]:
        """A detection per part of a face (touching blocks), each a square on its own visible edges."""
        out = []
        for i, part in enumerate(parts):
            beside = cv2.dilate(np.logical_or.reduce([p for j, p in enumerate(parts) if j != i]).astype(np.uint8),
                                np.ones((3, 3), np.uint8)) > 0  # fmt: skip
            xy, _, _ = self._outline(part, level, config, beside=beside)
            rect = self._occluded_square(xy, _min_rect(xy), level, found, config)
            size = min(config.sizes, key=lambda s: abs(s - rect[2]))
            if abs(rect[2] - size) > config.size_tolerance:
                continue
            cx, cy, w, h, angle = rect
            out.append(Detection(
                color=name, size=size, position=np.array([cx, cy, level - size / 2]),
                yaw=float((angle + math.pi / 4) % (math.pi / 2) - math.pi / 4), level=1,
                position_sigma=np.full(3, 5e-4), yaw_sigma=float(1e-3 / size), side=w, color_distance=cdist,
                corners=cv2.boxPoints(((cx, cy), (w, h), math.degrees(angle))).astype(float),
                pixels=int((part & face).sum()),
            ))  # fmt: skip
        return out

    def _occluded_square(self, xy, rect, level, found, config) -> tuple[float, float, float, float, float]:
        """The square under a block on top, fitted to its visible edges.

        Its side is the class nearest to the visible edges' extent among those that hold both them and the
        footprint of the block on it (``rect`` is returned unchanged when no class does).
        """
        cx, cy = rect[:2]
        above = [d.corners for d in found if _rests_on(d, level, cx, cy, config)]
        hull = np.concatenate([xy, *above]) if above else xy
        extent = max(_min_rect(hull)[2:4])
        fits = [s for s in sorted(config.sizes) if s >= extent - config.size_tolerance]
        if not fits:
            return rect
        seen = max(rect[2:4])
        side = min(fits, key=lambda s: abs(s - seen))
        inside = np.concatenate(above) if above else np.zeros((0, 2))
        # the outline runs through the edge pixels' centres, half a pixel inside the edge
        cx, cy, angle = _fit_square(xy, side - self.view.pixel_size, (cx, cy, rect[4]), inside)
        return cx, cy, side, side, angle

    def _footprint_pixels(self, det: Detection, config: DetectorConfig) -> np.ndarray:
        """The ROI's pixels a detection explains: inside its footprint (grown by the size tolerance) and no higher."""
        poly = det.corners + config.size_tolerance * np.sign(det.corners - det.position[:2])
        out = np.zeros(self.mask.shape, dtype=np.uint8)
        uv = _world_to_roi(poly, det, self.view, self.offset)
        cv2.fillConvexPoly(out, np.round(uv).astype(np.int32), 1)
        below_top = ~self.valid | (self.height < det.top + config.height_tolerance)
        return (out > 0) & below_top

    def _rest(self, explained: np.ndarray, config: DetectorConfig) -> Obstacle | None:
        """The component's pixels no detection explains, as an obstacle (None when too few)."""
        rest = self.mask & self.valid & ~explained
        if rest.sum() * self.view.pixel_size**2 < config.min_face_area:
            return None
        ys, xs = np.nonzero(rest)
        z = self.view.frame.depth[self.roi][ys, xs].astype(np.float64)
        rays = self.view.rays[self.roi][ys, xs]
        Pc = np.column_stack([rays[:, 0] * z, rays[:, 1] * z, z])
        P = Pc @ self.view.T[:3, :3].T + self.view.T[:3, 3]
        step = max(1, len(P) // 2000)
        lower = np.array([*P[:, :2].min(axis=0), 0.0])
        upper = P.max(axis=0)
        return Obstacle(lower, upper, P[::step].copy())


def _fit_square(
    xy: np.ndarray, side: float, start: tuple[float, float, float], inside: np.ndarray
) -> tuple[float, float, float]:
    """The square of side ``side`` [m] whose edges best fit the points ``xy`` (N, 2) and that holds ``inside``.

    Each edge point's distance from the square's boundary, and how far each ``inside`` point (M, 2) lies
    outside the square, are minimised by iteratively reweighted Gauss-Newton with Huber weights (0.5 mm),
    from ``start`` (centre x, y [m], angle [rad]), so stray points from the sharpening do not pull it. A
    three-parameter fit written out here: a general solver's overhead is most of its cost at this size.

    Returns:
        The centre x, y [m] and the angle [rad].
    """
    if len(xy) > 160:  # evenly along the outline: enough for the fit, and cheap
        xy = xy[np.linspace(0, len(xy) - 1, 160).astype(int)]
    p = np.asarray(start, dtype=float).copy()
    n_edge = len(xy)
    pts = np.concatenate([xy, inside]) if len(inside) else xy
    for _ in range(20):
        r, J = _square_residuals(pts, p, side)
        r[n_edge:] = np.maximum(r[n_edge:], 0.0)  # an inside point only counts outside the square
        J[n_edge:][r[n_edge:] == 0.0] = 0.0
        w = np.minimum(1.0, 0.0005 / np.maximum(np.abs(r), 1e-12))
        A = J.T @ (w[:, None] * J) + 1e-12 * np.eye(3)
        step = np.linalg.solve(A, -J.T @ (w * r))
        p += step
        if np.abs(step[:2]).max() < 1e-6 and abs(step[2]) < 1e-5:
            break
    return float(p[0]), float(p[1]), float(p[2])


def _square_residuals(pts: np.ndarray, p: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances of ``pts`` (N, 2) from the boundary of a square, and their Jacobian (N, 3).

    The square has its centre at p[:2], its angle p[2] and its side ``side``; the Jacobian is in (x, y, angle).
    """
    c, s = math.cos(p[2]), math.sin(p[2])
    d = pts - p[:2]
    u, v = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    on_u = np.abs(u) >= np.abs(v)
    su, sv = np.sign(u), np.sign(v)
    # d|u|/d(x, y, angle) = sign(u) (-cos, -sin, v); d|v| = sign(v) (sin, -cos, -u)
    J = np.where(on_u[:, None], su[:, None] * np.column_stack([np.full_like(u, -c), np.full_like(u, -s), v]),
                 sv[:, None] * np.column_stack([np.full_like(u, s), np.full_like(u, -c), -u]))  # fmt: skip
    return np.where(on_u, np.abs(u), np.abs(v)) - side / 2, J


def _rests_on(det: Detection, level: float, x: float, y: float, config: DetectorConfig) -> bool:
    """Whether the detection stands on a face at height ``level`` [m] seen around (x, y) [m].

    Its bottom is at that height and its centre within the largest block's side of (x, y).
    """
    on_level = abs(det.top - det.size - level) < config.height_tolerance
    return on_level and bool(np.hypot(det.position[0] - x, det.position[1] - y) < max(config.sizes))


def _min_rect(xy: np.ndarray) -> tuple[float, float, float, float, float]:
    """``cv2.minAreaRect`` of world points (N, 2) [m]: centre x, y [m], sides w, h [m], angle [rad]."""
    (cx, cy), (w, h), angle = cv2.minAreaRect((xy * 1000.0).astype(np.float32))  # in mm: float32 keeps 0.1 um
    return cx / 1000.0, cy / 1000.0, w / 1000.0, h / 1000.0, math.radians(angle)


def _split(rect, config: DetectorConfig) -> list[tuple[tuple[float, float, float, float, float], float]]:
    """The blocks a top-face rectangle holds, each with its side [m]; empty when none fits.

    The rectangle itself when it is a square of a known side, or a row of such squares side by side (touching
    blocks of one colour).
    """
    cx, cy, w, h, angle = rect
    long_axis = (
        np.array([math.cos(angle), math.sin(angle)]) if w >= h else np.array([-math.sin(angle), math.cos(angle)])
    )
    length, width = max(w, h), min(w, h)
    best = None
    for size in config.sizes:
        n = max(1, round(length / size))
        err = max(abs(width - size), abs(length - n * size) / n)
        if err <= config.size_tolerance and (best is None or err < best[0]):
            best = (err, size, n)
    if best is None:
        return []
    _, size, n = best
    step = length / n
    out = []
    for k in range(n):
        c = np.array([cx, cy]) + (k - (n - 1) / 2) * step * long_axis
        dims = (step, width) if w >= h else (width, step)
        out.append(((float(c[0]), float(c[1]), dims[0], dims[1], angle), size))
    return out


def _edge_residuals(xy: np.ndarray, rect) -> np.ndarray:
    """Distances [m] of outline points from the nearest side of the rectangle (centre x, y, w, h, angle)."""
    cx, cy, w, h, angle = rect
    c, s = math.cos(angle), math.sin(angle)
    local = (xy - (cx, cy)) @ np.array([[c, -s], [s, c]])
    return np.minimum(np.abs(np.abs(local[:, 0]) - w / 2), np.abs(np.abs(local[:, 1]) - h / 2))


def _world_to_roi(poly: np.ndarray, det: Detection, view: _HeightMap, offset: np.ndarray) -> np.ndarray:
    P = np.column_stack([poly, np.full(len(poly), det.top)])
    uv, _ = project(P, view.calibration.T_camera_world, view.frame.intrinsics)
    return uv - offset


def _stack_level(bottom: float, found: list[Detection], config: DetectorConfig) -> int:
    """The stack level of a block whose bottom is at height ``bottom`` [m]."""
    if bottom < config.height_tolerance:
        return 1
    below = [d for d in found if abs(d.top - bottom) < config.height_tolerance]
    if below:
        return below[0].level + 1
    # the fewest known blocks that fill the height under it
    for n in range(1, 10):
        sums = {round(sum(c), 4) for c in combinations_with_replacement(config.sizes, n)}
        if any(abs(s - bottom) < config.height_tolerance * math.sqrt(n) for s in sums):
            return n + 1
    return max(2, round(bottom / max(config.sizes)) + 1)
