import json
import sqlite3

import numpy as np
import pytest

from rx200_opt.bench import executors as executors_mod
from rx200_opt.bench import load, provenance, run_sweep
from rx200_opt.bench.cell_runner import DETERMINISTIC
from rx200_opt.bench.problems import checker_for, resolve, shipped_sets
from rx200_opt.bench.scenes import clutter
from rx200_opt.bench.stats import median_ci, ratio_ci
from rx200_opt.errors import BenchmarkError

SMALL = """
[sweep]
problems = ["open_board", "clutter:1:3"]
runs = 2
time_limit = 10.0
seed = 5
[[planner]]
name = "rrt_connect"
step_size = [0.1, 0.2]
maxiter = [10, 50]
[[planner]]
name = "ompl:RRTConnect"
range = [0.5]
"""


#: Planners that do reach their budget: the report's RRT with no straight-line try through clutter
#: (a budget too small for some cells), and OMPL's RRT* (anytime: it always spends the whole budget).
BUDGETED = """
[sweep]
problems = ["clutter:2:3"]
runs = 2
max_checks = 4000
wall_clock_cap = 60.0
seed = 9
[[planner]]
name = "rrt"
direct = false
step_size = [0.1, 0.3]
[[planner]]
name = "ompl:RRTstar"
[[planner]]
name = "rrt_connect"
max_checks = [400]
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def same(a, b):
    """Records equal on every field that does not measure the machine's speed."""
    keys = ("cell_id", "seed", "config", "problem", "run", *DETERMINISTIC)
    return all(json.dumps([x[k] for k in keys]) == json.dumps([y[k] for k in keys]) for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    return run_sweep(write(d, SMALL), out=d / "out", progress=False)


def test_sweep_expands_every_cell_with_content_seeds(tmp_path):
    """Cells = configurations x problems x runs; seeds depend on content, not order, and differ per cell."""
    sw = load(write(tmp_path, SMALL))
    cells = sw.cells()
    assert len(cells) == (4 + 1) * len(sw.problems) * 2
    assert len({c.seed for c in cells}) == len(cells)
    again = {c.cell_id: c.seed for c in load(write(tmp_path, SMALL, "t.toml")).cells()}
    assert all(again[c.cell_id] == c.seed for c in cells)
    other = load(write(tmp_path, SMALL.replace("seed = 5", "seed = 6"), "u.toml")).cells()
    assert sum(a.seed == b.seed for a, b in zip(cells, other, strict=True)) == 0


def test_local_and_dask_two_workers_identical(local_run, tmp_path):
    """A 2-worker Dask LocalCluster gives the records of the in-process executor, cell for cell."""
    res = run_sweep(write(tmp_path, SMALL), executor="dask", workers=2, out=tmp_path / "dask", progress=False)
    assert res["ran"] == len(local_run["records"])
    assert all(r["solved"] for r in res["records"])
    assert same(local_run["records"], res["records"])


def test_cells_that_spend_their_budget_are_identical_on_every_executor_and_order(tmp_path):
    """Cells ended by their check budget (failures and an anytime planner) give the same records in this
    process, in reverse order, and on a 2-worker Dask LocalCluster; none depends on the wall clock."""
    from rx200_opt.bench.cell_runner import run_cell

    path = write(tmp_path, BUDGETED)
    local = run_sweep(path, out=tmp_path / "local", progress=False)["records"]
    dask = run_sweep(path, executor="dask", workers=2, out=tmp_path / "dask", progress=False)["records"]
    cells = sorted(load(path).cells(), key=lambda c: c.cell_id)
    backwards = [run_cell(c) for c in cells[::-1]][::-1]
    stops = [r["stopped_by"] for r in local]
    assert all(r["deterministic"] for r in local) and "time" not in stops
    by_label = {lab: {r["stopped_by"] for r in local if r["label"] == lab} for lab in ("rrt", "ompl:RRTstar")}
    assert by_label["ompl:RRTstar"] == {"checks"} and "checks" in by_label["rrt"]
    assert any(not r["solved"] for r in local) and any(r["solved"] for r in local)
    assert {r["max_checks"] for r in local} == {4000, 400}
    assert same(local, dask) and same(local, backwards)
    text = (tmp_path / "local" / "results.md").read_text()
    assert f"Non-deterministic cells: **0 of {len(local)}**" in text


def test_wall_clock_cap_flags_the_cells_it_cuts(tmp_path):
    """A wall-clock cap reached before the budget: those cells are flagged and counted in the tables."""
    text = BUDGETED.replace("max_checks = 4000", "max_checks = 100000000").replace("= 60.0", "= 0.02").replace(
        "runs = 2", "runs = 1")  # fmt: skip
    res = run_sweep(write(tmp_path, text), out=tmp_path / "o", progress=False)
    star = [r for r in res["records"] if r["label"] == "ompl:RRTstar"]
    assert star and all(r["stopped_by"] == "time" and not r["deterministic"] for r in star)
    n_bad = sum(not r["deterministic"] for r in res["records"])
    text = (tmp_path / "o" / "results.md").read_text()
    assert f"Non-deterministic cells: **{n_bad} of {len(res['records'])}**" in text


def test_time_limit_becomes_a_check_budget_at_the_reference_cost(tmp_path):
    """A sweep's time_limit is a check budget at the documented reference cost; the cap a multiple of it."""
    from rx200_opt.bench.sweep import REFERENCE_CHECK_COST, WALL_CLOCK_FACTOR

    cells = load(write(tmp_path, SMALL)).cells()
    assert {c.budget for c in cells} == {round(10.0 / REFERENCE_CHECK_COST)}
    assert {c.wall_clock_cap for c in cells} == {WALL_CLOCK_FACTOR * round(10.0 / REFERENCE_CHECK_COST) *
                                                 REFERENCE_CHECK_COST}  # fmt: skip
    other = load(write(tmp_path, SMALL.replace("time_limit = 10.0", "time_limit = 5.0"), "t.toml")).cells()
    assert not {c.cell_id for c in cells} & {c.cell_id for c in other}


def test_outputs_one_db_row_per_cell_with_parameter_columns(local_run):
    """OMPL's database has a row per cell, the swept parameters as columns, and the logs one experiment per problem."""
    out = local_run["out"]
    con = sqlite3.connect(out / "sweep.db")
    cols = [r[1] for r in con.execute("PRAGMA table_info(runs)")]
    assert {"param_step_size", "param_maxiter", "param_range", "time", "simplified_solution_length"} <= set(cols)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == len(local_run["records"])
    n_exp = con.execute("SELECT COUNT(*) FROM experiments").fetchone()[0]
    assert n_exp == len(local_run["sweep"].problems) == len(list((out / "ompl").glob("*.log")))
    rows = con.execute("SELECT param_step_size, param_maxiter, solution_length FROM runs WHERE param_step_size=0.2")
    assert len(rows.fetchall()) == 2 * len(local_run["sweep"].problems) * 2
    text = (out / "results.md").read_text()
    assert "rrt_connect[step_size=0.2,maxiter=50]" in text and "tuned problems" in text
    run = provenance.parse(text)  # the table names its commit and the code it measured, for `bench stale`
    assert run is not None and run.load_end is not None and "rx200_opt/planning" in run.measures
    records_run = provenance.read(out / "records.json")  # the records name the same run
    assert records_run is not None and (records_run.commit, records_run.date, records_run.measures) == (
        run.commit, run.date, run.measures)  # fmt: skip
    assert sorted(p.name for p in (out / "plots").glob("*.png")) == [
        "ompl_RRTConnect_range.png", "rrt_connect_maxiter.png", "rrt_connect_step_size.png"
    ]  # fmt: skip
    assert not list(out.rglob("*.tmp*"))


def test_resume_runs_only_missing_cells(local_run, tmp_path):
    """--resume skips finished cells and gives the same records; without it an existing folder is refused."""
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(local_run["out"], out)
    cells = sorted((out / "cells").glob("*.json"))
    for f in cells[::3]:
        f.unlink()
    path = write(tmp_path, SMALL)
    with pytest.raises(BenchmarkError, match="--resume"):
        run_sweep(path, out=out, progress=False)
    res = run_sweep(path, out=out, resume=True, progress=False)
    assert res["ran"] == len(cells[::3]) and res["skipped"] == len(cells) - len(cells[::3])
    assert same(local_run["records"], res["records"])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (SMALL.replace('name = "rrt_connect"', 'name = "rrt_fast"'), "unknown planner 'rrt_fast'"),
        (SMALL.replace("step_size", "stepsize"), "stepsize"),
        (SMALL.replace("range = [0.5]", "Nope = 3"), "'Nope'"),
        (SMALL.replace('"open_board"', '"no_such_scene"'), r"problems\[0\]: unknown problem set 'no_such_scene'"),
        (SMALL.replace('"clutter:1:3"', '"clutter:9:3"'), "clutter level"),
        (SMALL.replace("runs = 2", "runs = 0"), "runs must be an integer >= 1"),
        (SMALL.replace("[sweep]", "[sweeps]"), "unknown table 'sweeps'"),
        (SMALL.replace("runs = 2", "runs = = 2"), "malformed TOML"),
        (SMALL.replace("maxiter = [10, 50]", "maxiter = [10, -1]"), "'maxiter'"),
        (SMALL.replace("seed = 5", "seed = 5\nmax_checks = 0"), r"max_checks must be an integer in \[1, "),
        (SMALL.replace("seed = 5", "seed = 5\nwall_clock_cap = -1.0"), "wall_clock_cap must be a number of seconds"),
        (SMALL.replace("maxiter = [10, 50]", "max_checks = [10, 0.5]"), "'max_checks'"),
    ],
)
def test_bad_sweep_files_name_the_key_and_write_nothing(tmp_path, text, match):
    """A bad planner, parameter, problem or file: a BenchmarkError naming it, and no output folder."""
    with pytest.raises(BenchmarkError, match=match):
        run_sweep(write(tmp_path, text), out=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_names_address_and_writes_nothing(tmp_path, monkeypatch):
    """--scheduler at an address where nothing listens: a BenchmarkError naming it, and no output."""
    monkeypatch.setattr(executors_mod, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(BenchmarkError, match=r"tcp://127\.0\.0\.1:9"):
        run_sweep(write(tmp_path, SMALL), executor="dask", scheduler="tcp://127.0.0.1:9", out=tmp_path / "o",
                  progress=False)  # fmt: skip
    assert not (tmp_path / "o").exists()
    with pytest.raises(BenchmarkError, match="--scheduler needs --executor dask"):
        run_sweep(write(tmp_path, SMALL), scheduler="tcp://127.0.0.1:9", out=tmp_path / "o", progress=False)


def test_shipped_sets_have_both_splits_and_valid_problems():
    """Shipped sets: tuned and held-out apart; every start and goal is free in its own world (carried block too)."""
    sets = shipped_sets()
    assert {"towers", "clutter_4_100", "task_1", "task_5"} <= set(sets)
    tuned, held = resolve("split:tuned"), resolve("split:held_out")
    assert tuned and held and not {p.name for p in tuned} & {p.name for p in held}
    assert {p.set for p in held} >= {"clutter_1_100", "task_2"}
    carrying = [p for p in held if "carrying" in p.name]
    assert carrying
    for p in tuned[::7] + held[::3] + carrying[:2]:
        checker = checker_for(p.world)
        assert checker.are_free(np.vstack([p.start_array, p.goals_array])).all()
    assert checker_for(carrying[0].world).scene.carried is not None


def test_clutter_is_seeded_and_grows_with_level():
    """The same (level, seed) gives the same scene; higher levels hold more blocks."""
    a, b = clutter(3, 7).to_dict(), clutter(3, 7).to_dict()
    assert a == b and clutter(3, 8).to_dict() != a
    counts = [len(clutter(level, 7).blocks) for level in (1, 2, 3, 4)]
    assert counts == sorted(counts) and counts[0] < counts[-1]


def test_bootstrap_intervals_hold_the_estimate():
    """Median and ratio intervals contain the estimate and narrow with more samples."""
    rng = np.random.default_rng(0)
    x, y = rng.lognormal(0.0, 0.5, 200), rng.lognormal(np.log(2.0), 0.5, 200)
    m, lo, hi = median_ci(x)
    assert lo <= m <= hi and lo < np.median(x) < hi
    r, rlo, rhi = ratio_ci(x, y)
    assert rlo <= r <= rhi and rhi < 1.0 and 0.3 < r < 0.7
    _, lo2, hi2 = median_ci(x[:20])
    assert hi2 - lo2 > hi - lo
