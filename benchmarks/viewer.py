"""Offline replay pages: size and time to open, in headless Chromium, on this machine.

The demo's task 1 (seed 0, 6 blocks) and the swap mission, in the MuJoCo world as the demo runs them
(--world kinematic for the other), are recorded,
exported as self-contained pages (rx200_opt.viewer.export_html), and each page is opened ROUNDS
times in a fresh browser page with every network request refused. "Open" is timed from the
navigation to the first drawn frame of the scene: the embedded recording decoded, the 3-D canvas
present and a drawn picture on it (the canvas's pixels read back through a screenshot). Medians and
the worst round are written to benchmarks/results/viewer.md. --figure writes the README figure
(docs/viewer_task1.png): the task 1 page seeked to a moment when the arm carries a block.

Targets (issue #13): the task 1 page <= 20 MB, open <= 2 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rx200_opt.bench.provenance import capture, header  # noqa: E402
from rx200_opt.demo import swap_mission  # noqa: E402
from rx200_opt.robot import Robot  # noqa: E402
from rx200_opt.tasks.missions import random_scene, run_task  # noqa: E402
from rx200_opt.viewer import Replay, export_html  # noqa: E402

#: The code these figures depend on (``rx200-opt bench stale``).
MEASURES = ("benchmarks/viewer.py", "rx200_opt/viewer", "rx200_opt/run_record.py", "rx200_opt/tasks",
            "rx200_opt/demo.py", "rx200_opt/sim")  # fmt: skip
SIZE_TARGET = 20e6  # [bytes]
OPEN_TARGET = 2.0  # [s]


def _drawn(png: bytes) -> bool:
    from io import BytesIO

    from PIL import Image

    img = np.asarray(Image.open(BytesIO(png)).convert("RGB"))
    return len(np.unique(img.reshape(-1, 3) // 8, axis=0)) > 50


#: Injected before the page's own scripts. It notes when the embedded recording is decoded (the
#: client logs it), and reads the 3-D canvas back every animation frame (its WebGL context kept with
#: preserveDrawingBuffer, which makes the frames a little dearer: the figure is conservative) until
#: a picture is drawn on it: more than 50 colours on a 100 x 65 copy (a blank canvas has one). Both
#: on the page's own clock, from the navigation's start.
_PROBE = """
(() => {
  const log = console.log.bind(console);
  console.log = (...args) => {
    log(...args);
    if (String(args[0]).includes("Embedded data loaded") && window.__rx200_loaded === undefined) {
      window.__rx200_loaded = performance.now();
    }
  };
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs) {
    if (type === "webgl" || type === "webgl2") attrs = Object.assign({}, attrs || {}, {preserveDrawingBuffer: true});
    return getContext.call(this, type, attrs);
  };
  const small = document.createElement("canvas");
  small.width = 100;
  small.height = 65;
  const poll = () => {
    const c = [...document.querySelectorAll("canvas")].sort((a, b) => b.width * b.height - a.width * a.height)[0];
    if (c && c.width > 0 && window.__rx200_loaded !== undefined) {
      const ctx = small.getContext("2d", {willReadFrequently: true});
      ctx.drawImage(c, 0, 0, small.width, small.height);
      const d = ctx.getImageData(0, 0, small.width, small.height).data;
      const seen = new Set();
      for (let i = 0; i < d.length; i += 4) seen.add(((d[i] >> 3) << 10) | ((d[i + 1] >> 3) << 5) | (d[i + 2] >> 3));
      if (seen.size > 50) {
        window.__rx200_drawn = performance.now();
        return;
      }
    }
    requestAnimationFrame(poll);
  };
  requestAnimationFrame(poll);
})();
"""


def open_time(browser, page_file: Path, viewport=(1000, 650)) -> tuple[float, float, float]:
    """Seconds to open a page with the network refused: (decoded, drawn, confirmed).

    decoded and drawn are on the page's clock from the navigation's start: the embedded recording
    decoded, then the scene drawn on the canvas (:data:`_PROBE`). confirmed is on this process's
    clock: until a Playwright screenshot of the canvas shows a drawn scene (it includes the
    screenshot's own cost, seconds for the first one of a page with software WebGL).
    """
    context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    asked: list[str] = []

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            asked.append(r.request.url)
            r.abort()

    context.route("**/*", route)
    context.add_init_script(_PROBE)
    page = context.new_page()
    try:
        t0 = time.perf_counter()
        page.goto(page_file.as_uri())
        canvas = page.locator("canvas").first
        canvas.wait_for(timeout=60000)
        while not _drawn(canvas.screenshot()):
            page.wait_for_timeout(20)
        confirmed = time.perf_counter() - t0
        page.wait_for_function("window.__rx200_drawn !== undefined", timeout=60000)
        decoded, drawn = page.evaluate("[window.__rx200_loaded, window.__rx200_drawn]")
        if asked:
            raise RuntimeError(f"the offline page asked the network for {asked}")
        return decoded / 1e3, drawn / 1e3, confirmed
    finally:
        context.close()


def figure(browser, page_file: Path, out: Path, fraction: float) -> None:
    """Screenshot of the page seeked to ``fraction`` of its timeline."""
    context = browser.new_context(viewport={"width": 1100, "height": 680}, device_scale_factor=1)
    page = context.new_page()
    page.goto(page_file.as_uri())
    page.locator("canvas").first.wait_for(timeout=60000)
    # close the software-rendering notice, then seek (seeking pauses the player)
    for button in page.locator(".mantine-Notification-closeButton").all():
        button.click()
    slider = page.locator(".mantine-Slider-root").first
    slider.wait_for(timeout=60000)
    box = slider.bounding_box()
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(out))
    context.close()


def record_runs(world: str) -> dict[str, object]:
    """The task 1 and swap mission recordings, by the name their rows carry."""
    robot = Robot()
    result = run_task(1, seed=0, blocks=6, robot=robot, scene=random_scene(0, 6, task=1), world=world, record=True)
    _, swap_world, _, _ = swap_mission(robot, 0, world=world)
    return {"task 1 (seed 0, 6 blocks)": result.record, "swap mission": swap_world.recorder.record}


def export_pages(runs: dict[str, object], tmp: Path) -> tuple[dict[str, Path], list[list]]:
    """Each recording exported as a page: the pages by name, and per page its motions, duration, size, export time."""
    rows, pages = [], {}
    for name, record in runs.items():
        replay = Replay.from_record(record)
        t = time.perf_counter()
        page = export_html(replay, tmp / f"{name.split()[0]}_{len(pages)}.html")
        export_s = time.perf_counter() - t
        pages[name] = page
        rows.append([name, len(replay.entries), replay.duration, os.path.getsize(page), export_s])
    return pages, rows


def open_pages(exe: str, pages: dict[str, Path], rounds: int, figure_of=None) -> dict[str, list]:
    """Each page opened ``rounds`` times, round robin (a burst of load costs each page one round).

    Returns, per page, (decoded, drawn, confirmed) [s] of every round; ``figure_of`` (the task 1 record)
    also writes the README figure.
    """
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox", "--use-angle=swiftshader"])
        try:
            open_time(browser, pages[next(iter(pages))])  # warm-up: the browser's own start-up is not the page's
            times: dict[str, list] = {name: [] for name in pages}
            for _ in range(rounds):
                for name, page in pages.items():
                    times[name].append(open_time(browser, page))
            if figure_of is not None:
                # the moment the arm carries its second block, halfway through the carrying move
                grasp = [e for e in figure_of.events if e.kind == "grasp"][1]
                carry = next(m for m in figure_of.motions if m.t0 >= grasp.time and m.kind == "plan")
                t = 0.5 * (carry.t0 + carry.t1)
                page = pages["task 1 (seed 0, 6 blocks)"]
                figure(browser, page, ROOT / "docs" / "viewer_task1.png", t / figure_of.duration)
        finally:
            browser.close()
    return times


def report(args: argparse.Namespace, exe: str, rows: list[list], times: dict[str, list]) -> list[str]:
    """The results table: per page its size, export and open times against the targets, then every round."""
    lines = [
        "# Offline replay pages (rx200-opt view --export)",
        "",
        f"`python benchmarks/viewer.py --rounds {args.rounds} --world {args.world}` (runs in the {args.world} world): "
        f"each page opened {args.rounds} times in headless Chromium ({Path(exe).name}, software WebGL: SwiftShader), "
        "round robin, in a fresh browser context each time, every network request refused. On the page's clock "
        "from the navigation's start: *decoded* = the embedded recording decoded, *drawn* = the scene drawn "
        "on the canvas (read back in the page every frame); *confirmed* = until a Playwright screenshot shows "
        "the drawn scene (this process's clock; includes the first screenshot's own cost, seconds with "
        "software WebGL). The machine's load is in the provenance block above.",
        "",
        "| run | motions | replay [s] | page [MB] | export [s] | decoded [s] | drawn [s] | drawn worst [s] "
        "| confirmed [s] | size <= 20 MB | drawn <= 2 s (median) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, n, dur, size, export_s in rows:
        dec, drawn, conf = (statistics.median(x[i] for x in times[name]) for i in range(3))
        worst = max(x[1] for x in times[name])
        lines.append(
            f"| {name} | {n} | {dur:.1f} | {size / 1e6:.2f} | {export_s:.2f} | {dec:.2f} | {drawn:.2f} | {worst:.2f} "
            f"| {conf:.2f} | {'met' if size <= SIZE_TARGET else 'MISSED'} "
            f"| {'met' if drawn <= OPEN_TARGET else 'MISSED'} |"
        )
    lines += ["", "Every round, drawn / confirmed [s]:", ""]
    lines += [f"- {name}: " + ", ".join(f"{x[1]:.2f} / {x[2]:.2f}" for x in ts) for name, ts in times.items()]
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9, help="openings of each page (default: %(default)s)")
    ap.add_argument("--figure", action="store_true", help="write docs/viewer_task1.png")
    ap.add_argument("--world", choices=("mujoco", "kinematic"), default="mujoco", help="world (default: mujoco)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "viewer.md")
    args = ap.parse_args()
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise SystemExit("chromium is not installed (apt-get install chromium)")
    run = capture(MEASURES)
    tmp = Path(tempfile.mkdtemp())
    try:
        runs = record_runs(args.world)
        pages, rows = export_pages(runs, tmp)
        times = open_pages(exe, pages, args.rounds, runs["task 1 (seed 0, 6 blocks)"] if args.figure else None)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    text = header(run) + "\n".join(report(args, exe, rows, times)) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
