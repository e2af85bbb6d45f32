"""An offline replay: one self-contained HTML page that plays a replay with no server and no network.

viser records scene messages with the time between them (its scene serializer) and embeds the
recording, base64-encoded, in its own built client (one HTML file in the wheel, scripts, styles,
fonts and the environment map inlined). The page's player has play/pause, a timeline slider and a
speed choice. :func:`export_html` draws the scene into a short-lived local server on an ephemeral
port (nothing connects to it), records one frame per ``1 / fps`` seconds of the replay (only the
nodes that moved), and writes the page.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rx200_opt.errors import InputError, ViewerError
from rx200_opt.scene import Board
from rx200_opt.viewer.arm import ArmGeometry
from rx200_opt.viewer.drawing import SceneDrawing
from rx200_opt.viewer.replay import Replay

__all__ = ["EXPORT_FPS", "check_writable", "export_html", "quiet", "status_text"]

#: Frames per second of replay time in an exported page.
EXPORT_FPS = 30.0

#: Where the page's camera starts, and what it looks at (world frame) [m].
CAMERA_POSITION = (0.38, -0.48, 0.42)
CAMERA_LOOK_AT = (0.0, 0.12, 0.06)


def quiet() -> contextlib.AbstractContextManager:
    """Silence viser's start banner and stop line (the viewer prints its own address)."""
    return contextlib.redirect_stdout(io.StringIO())


def status_text(replay: Replay, t: float) -> str:
    """The caption of the instant ``t``: the motion playing and the last event."""
    k = replay.entry_at(t)
    n = len(replay.entries)
    if k < 0:
        text = f"0 / {n} motions"
    else:
        e = replay.entries[k]
        text = f"motion {k + 1} / {n} ({e.kind}): {e.label}"
    hit = replay.collision(t)
    if hit is not None:
        text += f"  |  COLLISION {hit.pair[0]} / {hit.pair[1]}" if hit.pair else "  |  COLLISION"
    else:
        failed = replay.recent(t, "failure")
        if failed is not None:
            reason = failed.detail if len(failed.detail) <= 90 else failed.detail[:87] + "..."
            text += f"  |  FAILED: {reason}"
    return text


def setup_view(server) -> None:
    """Camera, up axis and grid of every rx200-opt view (live or exported)."""
    server.scene.set_up_direction("+z")
    # no shadow maps: they double the cost of a frame, which matters in software-rendered browsers
    server.scene.configure_default_lights(cast_shadow=False)
    # and no environment map (image-based light): building its mip chain takes a software renderer
    # tens of seconds on the first frame; a sky/ground light and the default lights shade the scene
    server.scene.configure_environment_map(None)
    server.scene.add_light_hemisphere("/sky", sky_color=(255, 255, 255), ground_color=(120, 110, 100), intensity=1.6)
    server.initial_camera.position = CAMERA_POSITION
    server.initial_camera.look_at = CAMERA_LOOK_AT
    # under the board slab (coplanar lines would flicker through it), so it shows only around the board
    server.scene.add_grid("/grid", width=1.2, height=1.0, cell_size=0.05, section_size=0.25, position=(0, 0.1, -0.0105))


def check_writable(path: str | Path, suffix: str) -> Path:
    """``path`` as a Path, checked to end in ``suffix`` and to lie in a writable folder.

    Raises:
        ViewerError: Another suffix, a missing or read-only folder.
    """
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise ViewerError(f"the file must end in {suffix}: got {str(path)!r}; give a name like replay{suffix}")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ViewerError(f"cannot write {str(p)!r}: folder {str(folder)!r} does not exist; create it first")
    if p.is_dir():
        raise ViewerError(f"cannot write {str(p)!r}: it is a folder; give a file name")
    if not os.access(folder, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ViewerError(f"cannot write {str(p)!r}: no write permission there; choose a writable folder")
    return p


def export_html(
    replay: Replay,
    path: str | Path,
    *,
    arm: ArmGeometry | None = None,
    board: Board | None = None,
    paths: Sequence[np.ndarray] = (),
    fps: float = EXPORT_FPS,
    margin: float | None = None,
    dark_mode: bool = False,
) -> Path:
    """Write ``replay`` as one self-contained HTML page that plays offline.

    Args:
        replay: What to play.
        path: The page to write (``.html``).
        arm: The arm's geometry (the packaged RX-200's when None).
        board: The board's bounds (the default board when None).
        paths: Joint paths (K, nq) to draw as a tool line with faint arms at the waypoints.
        fps: Frames per second of replay time.
        margin: Draw the collision margin this much around each link [m], or None.
        dark_mode: The page's dark colour scheme.

    Returns:
        The path written.

    Raises:
        ViewerError: The page cannot be written there (the message says why).
        InputError: A non-positive ``fps``.
    """
    import viser

    p = check_writable(path, ".html")
    if not (isinstance(fps, int | float) and fps > 0):
        raise InputError(f"fps must be a positive number of frames per second, got {fps!r}")
    arm = ArmGeometry() if arm is None else arm
    with quiet():
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        setup_view(server)
        drawing = SceneDrawing(server, arm, replay.blocks, board, margin)
        for Q in paths:
            drawing.add_path(Q)
        times = replay.frame_times(fps)
        drawing.show(replay.frame(times[0]), status_text(replay, times[0]))
        serializer = server.get_scene_serializer()
        for t_prev, t in itertools.pairwise(times):
            serializer.insert_sleep(float(t - t_prev))
            drawing.show(replay.frame(t), status_text(replay, t))
        server.flush()
        html = serializer.as_html(dark_mode=dark_mode)
    finally:
        with quiet():
            server.stop()
    # write through a temporary file beside the target, so a failed write leaves no half page
    try:
        fd, tmp = tempfile.mkstemp(suffix=".html.part", dir=p.parent if str(p.parent) else ".")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(html)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a page is meant to be shared
        os.replace(tmp, p)
    except OSError as exc:
        raise ViewerError(f"cannot write {str(p)!r}: {exc.strerror or exc}; choose a writable folder") from exc
    return p
