"""Offline replay pages: size and time to open, in headless Chromium, on this machine.

The demo's task 1 (seed 0, 6 blocks, the kinematic world) and the swap mission are recorded,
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

from rx200_opt.demo import swap_mission  # noqa: E402
from rx200_opt.robot import Robot  # noqa: E402
from rx200_opt.tasks.missions import random_scene, run_task  # noqa: E402
from rx200_opt.viewer import Replay, export_html  # noqa: E402

SIZE_TARGET = 20e6  # [bytes]
OPEN_TARGET = 2.0  # [s]


def _drawn(png: bytes) -> bool:
    from io import BytesIO

    from PIL import Image

    img = np.asarray(Image.open(BytesIO(png)).convert("RGB"))
    return len(np.unique(img.reshape(-1, 3) // 8, axis=0)) > 50


def open_time(browser, page_file: Path, viewport=(1000, 650)) -> float:
    """Seconds from navigation to a drawn first frame, with the network refused."""
    context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    asked: list[str] = []

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            asked.append(r.request.url)
            r.abort()

    context.route("**/*", route)
    page = context.new_page()
    loaded = []
    page.on("console", lambda m: loaded.append(time.perf_counter()) if "Embedded data loaded" in m.text else None)
    try:
        t0 = time.perf_counter()
        page.goto(page_file.as_uri())
        canvas = page.locator("canvas").first
        canvas.wait_for(timeout=60000)
        while not _drawn(canvas.screenshot()):
            page.wait_for_timeout(20)
        t = time.perf_counter() - t0
        if asked:
            raise RuntimeError(f"the offline page asked the network for {asked}")
        if not loaded:
            raise RuntimeError("the page never reported its embedded recording loaded")
        return t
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9, help="openings of each page (default: %(default)s)")
    ap.add_argument("--figure", action="store_true", help="write docs/viewer_task1.png")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "viewer.md")
    args = ap.parse_args()
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise SystemExit("chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    robot = Robot()
    tmp = Path(tempfile.mkdtemp())
    runs = {}
    t = time.perf_counter()
    result = run_task(1, seed=0, blocks=6, robot=robot, scene=random_scene(0, 6, task=1), record=True)
    runs["task 1 (seed 0, 6 blocks)"] = (result.record, time.perf_counter() - t)
    t = time.perf_counter()
    _, world, _, _ = swap_mission(robot, 0)
    runs["swap mission"] = (world.recorder.record, time.perf_counter() - t)
    rows = []
    pages = {}
    for name, (record, _) in runs.items():
        replay = Replay.from_record(record)
        t = time.perf_counter()
        page = export_html(replay, tmp / f"{name.split()[0]}_{len(pages)}.html")
        export_s = time.perf_counter() - t
        pages[name] = page
        rows.append([name, len(replay.entries), replay.duration, os.path.getsize(page), export_s])
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox", "--use-angle=swiftshader"])
        try:
            open_time(browser, pages[next(iter(pages))])  # warm-up: the browser's own start-up is not the page's
            times = {name: [] for name in pages}
            for _ in range(args.rounds):
                for name, page in pages.items():  # round robin: a burst of load costs each page one round
                    times[name].append(open_time(browser, page))
            if args.figure:
                figure(browser, pages["task 1 (seed 0, 6 blocks)"], ROOT / "docs" / "viewer_task1.png", 0.17)
        finally:
            browser.close()
    load = os.getloadavg()
    lines = [
        "# Offline replay pages (rx200-opt view --export)",
        "",
        f"`python benchmarks/viewer.py --rounds {args.rounds}`: each page opened {args.rounds} times in headless "
        f"Chromium ({Path(exe).name}, software WebGL), round robin, every network request refused; open = "
        "navigation to the first drawn frame (embedded recording decoded, canvas drawn). Machine load "
        f"(1/5/15 min) at the end: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores.",
        "",
        "| run | motions | replay [s] | page [MB] | export [s] | open median [s] | open worst [s] "
        "| size target | open target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, n, dur, size, export_s in rows:
        ts = times[name]
        med, worst = statistics.median(ts), max(ts)
        lines.append(
            f"| {name} | {n} | {dur:.1f} | {size / 1e6:.2f} | {export_s:.2f} | {med:.2f} | {worst:.2f} | "
            f"{'met' if size <= SIZE_TARGET else 'MISSED'} (<= 20 MB) | "
            f"{'met' if med <= OPEN_TARGET else 'MISSED'} (<= 2 s, median) |"
        )
    lines += ["", "Every round [s]:", ""]
    lines += [f"- {name}: " + ", ".join(f"{x:.2f}" for x in ts) for name, ts in times.items()]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
