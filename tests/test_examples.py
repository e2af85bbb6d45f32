"""The example scripts run as a lab would run them."""

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pick_and_place_example_exports_the_motion(tmp_path):
    """The lab script loads a scene file, moves the block and writes trajectories and a joint stream."""
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps({"blocks": [{"name": "g", "color": "green", "pose_t": [0.15, 0.2, 0.019]}]}))
    out = tmp_path / "out"
    assert load("pick_and_place").main([str(scene), "--to", "-0.15", "0.2", "--out", str(out), "--rate", "50"]) == 0
    after = json.loads((out / "scene_after.json").read_text())["blocks"][0]
    np.testing.assert_allclose(after["pose_t"][:2], (-0.15, 0.2), atol=0.002)
    with open(out / "joint_stream.csv") as fh:
        rows = list(csv.reader(fh))
    t = np.array([float(r[0]) for r in rows[1:]])
    assert rows[0][0] == "t" and len(rows[0]) == 6 and np.all(np.diff(t) > 0)
    assert len(list(out.glob("0*.csv"))) >= 6


def test_pick_and_place_example_reports_unreachable_targets(tmp_path, capsys):
    """An unreachable target exits with code 2 and says why."""
    code = load("pick_and_place").main(["--to", "0.6", "0.4", "--out", str(tmp_path)])
    assert code == 2 and "out of reach" in capsys.readouterr().err


def test_watch_a_task_example_writes_an_offline_page(tmp_path):
    """The lab script runs a task with a record and writes its replay page."""
    page = tmp_path / "t.html"
    assert load("watch_a_task").main(["1", "--world", "kinematic", "--blocks", "1", "--export", str(page)]) == 0
    assert "__VISER_EMBED_DATA__" in page.read_text()


def test_watch_a_task_example_reports_a_bad_page_path(tmp_path, capsys):
    """An export path in a missing folder exits with code 2 and says what to change."""
    code = load("watch_a_task").main(["1", "--world", "kinematic", "--blocks", "1", "--export",
                                      str(tmp_path / "no" / "t.html")])  # fmt: skip
    assert code == 2 and "create it first" in capsys.readouterr().err


def test_planner_variant_example_sweeps_the_variant_beside_the_project_and_ompl(tmp_path, capsys):
    """The user's variant, rrt_connect and OMPL's RRTConnect are swept alike; every cell solved, deterministic."""
    out = tmp_path / "sweep"
    assert load("planner_variant").main(["--problems", "towers", "--runs", "1", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    configs = {line.split()[0]: line.split()[1] for line in lines[1:5]}
    assert set(configs) == {"extend_extend[reach=0.5]", "extend_extend[reach=1.0]", "ompl:RRTConnect", "rrt_connect"}
    records = json.loads((out / "records.json").read_text())["records"]
    assert len(records) == 16 and all(r["solved"] and r["deterministic"] for r in records)
