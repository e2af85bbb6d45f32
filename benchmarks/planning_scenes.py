"""Scenes and problems of the planner benchmark: the builders live in ``rx200_opt.bench.scenes``.

This module keeps the names the benchmarks import (``SCENES_DIR``, ``problems``, ``random_scene``,
...) and writes the fixed scenes to benchmarks/scenes/ (``python benchmarks/planning_scenes.py``).
"""

from __future__ import annotations

import pathlib

from rx200_opt.bench.scenes import (  # noqa: F401 (re-exported for the benchmarks)
    COLORS,
    FIXED,
    KEY_BLOCKS,
    Problem,
    grasps,
    problems,
    random_scene,
    top_blocks,
)

SCENES_DIR = pathlib.Path(__file__).resolve().parent / "scenes"


def write_scenes(random_seeds=(1, 2, 3)) -> list[pathlib.Path]:
    """Write the fixed scenes and the random ones of ``random_seeds`` to benchmarks/scenes/."""
    SCENES_DIR.mkdir(parents=True, exist_ok=True)
    out = []
    makers = dict(FIXED) | {f"random_{k}": (lambda k=k: random_scene(k)) for k in random_seeds}
    for name, make in makers.items():
        path = SCENES_DIR / f"{name}.json"
        make().save(path)
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write_scenes():
        print("wrote", p)
