"""``rx200-opt bench sweep SWEEP.toml``: run a sweep's cells on an executor and write its results.

Output folder (``--out``, default ``sweep_<name>``):

- ``cells/<cell_id>.json``: one record per finished cell, each written atomically as it arrives;
  ``--resume`` skips the cells found there (a cell's id is a digest of its content, so a changed
  sweep makes new cells and never reuses stale ones);
- ``records.json``: ``{"provenance": ..., "records": [...]}``: the run's provenance and every record
  of the sweep, sorted by cell id;
- ``ompl/<problem>.log`` (OMPL's benchmark log format) and ``sweep.db`` (their SQLite database, made
  by OMPL's reader: Planner Arena and ``ompl_benchmark_statistics.py`` read it; one row per cell in
  ``runs``, the parameters as ``param_*`` columns);
- ``results.md`` (tables per split, medians with bootstrap 95 % intervals), opening with the run's
  provenance block (commit, date, load, command, :data:`MEASURES` and the sweep file:
  :mod:`rx200_opt.bench.provenance`), and ``plots/`` (success, time, length and waypoints per swept
  parameter).

Everything is validated before any file is written (planners, parameters, problems, the file, the
scheduler); every output file is replaced atomically, so an interrupted sweep leaves finished cells
and no half-written file.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import socket
import time
from pathlib import Path

from rx200_opt.bench import sweep as sweep_mod
from rx200_opt.bench.executors import make_executor
from rx200_opt.bench.ompl_log import cpu_info, experiment_log, safe_name, write_database
from rx200_opt.bench.problems import write_atomic
from rx200_opt.bench.provenance import KEY, Provenance, as_dict, capture, header, repository_root
from rx200_opt.bench.report import nondeterministic, parameter_plots, tables
from rx200_opt.errors import BenchmarkError
from rx200_opt.extras import require

#: The code every sweep's figures depend on (``rx200-opt bench stale``); the sweep file is added to them.
MEASURES = ("rx200_opt/bench", "rx200_opt/planning", "rx200_opt/collision", "rx200_opt/scene.py",
            "rx200_opt/robot.py", "rx200_opt/urdf")  # fmt: skip


def sweep_measures(path: str | Path) -> tuple[str, ...]:
    """:data:`MEASURES` and the sweep file, where it lies in the checkout (as a path from its root)."""
    root = repository_root()
    where = Path(path).resolve()
    if root is None or not where.is_relative_to(root.resolve()):
        return MEASURES
    return (*MEASURES, where.relative_to(root.resolve()).as_posix())


def _load_cells(cells_dir: Path, wanted: set[str]) -> dict[str, dict]:
    done = {}
    if cells_dir.is_dir():
        for f in cells_dir.glob("*.json"):
            if f.stem in wanted:
                try:
                    done[f.stem] = json.loads(f.read_text())
                except (OSError, json.JSONDecodeError):
                    continue  # unreadable: run it again
    return done


def _json(obj) -> str:
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(obj), indent=1, sort_keys=True) + "\n"


def _restore(rec: dict) -> dict:
    for k in ("raw_length", "length"):
        if rec.get(k) is None:
            rec[k] = math.nan
    return rec


def run_sweep(
    path: str | Path,
    executor: str = "local",
    workers: int = 1,
    scheduler: str | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict:
    """Run the sweep file ``path`` (or a loaded :class:`~rx200_opt.bench.sweep.Sweep`) and write its results to ``out``.

    Returns:
        ``{"sweep": Sweep, "records": [...], "out": Path, "elapsed": s, "ran": n, "skipped": n}``.

    Raises:
        BenchmarkError: A bad sweep file or option, an unreachable scheduler, or an existing output
            folder with results and no ``resume`` (nothing is written in either case).
    """
    sw = path if isinstance(path, sweep_mod.Sweep) else sweep_mod.load(path)
    cells = sw.cells()
    out = Path(out) if out is not None else Path(f"sweep_{sw.name}")
    cells_dir = out / "cells"
    wanted = {c.cell_id for c in cells}
    done = _load_cells(cells_dir, wanted) if resume else {}
    if not resume and cells_dir.is_dir() and any(cells_dir.glob("*.json")):
        raise BenchmarkError(f"--out {out} already holds sweep results; pass --resume to continue them or "
                             "choose another folder")  # fmt: skip
    todo = [c for c in cells if c.cell_id not in done]
    run = capture(sweep_measures(sw.path))
    started = datetime.datetime.now(datetime.UTC)
    t0 = time.perf_counter()
    with make_executor(executor, workers, scheduler) as ex:  # connects (or raises) before writing
        cells_dir.mkdir(parents=True, exist_ok=True)
        bar = _bar(len(cells), len(done), progress, f"{sw.name} on {ex.where}")
        try:
            for cell, rec in ex.map(todo):
                write_atomic(cells_dir / f"{cell.cell_id}.json", _json(rec))
                done[cell.cell_id] = rec
                if bar is not None:
                    bar.set_postfix_str(f"{cell.problem.name} {cell.config}"[:60], refresh=False)
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
    elapsed = time.perf_counter() - t0
    records = [_restore(dict(done[c.cell_id])) for c in sorted(cells, key=lambda c: c.cell_id)]
    write_outputs(sw, records, out, started, elapsed, executor, workers, scheduler, run)
    return {"sweep": sw, "records": records, "out": out, "elapsed": elapsed, "ran": len(todo),
            "skipped": len(cells) - len(todo)}  # fmt: skip


def _bar(total: int, initial: int, progress: bool, desc: str):
    if not progress:
        return None
    require("bench", "a sweep's progress bar")
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="cell", desc=desc[:50], dynamic_ncols=True)


def write_outputs(sw, records: list[dict], out: Path, started, elapsed: float, executor: str, workers: int,
                  scheduler: str | None, run: Provenance | None = None) -> None:  # fmt: skip
    """Write records.json, the OMPL logs, the database, results.md and the plots (each atomically).

    ``run`` is the sweep's provenance from its start (default: captured now); it opens ``results.md``.
    """
    run = run if run is not None else capture(sweep_measures(sw.path))
    write_atomic(out / "records.json", _json({KEY: as_dict(run), "records": records}))
    log_dir = out / "ompl"
    logs = []
    date = started.strftime("%Y-%m-%d %H:%M:%S")
    for prob in sw.problems:
        recs = [r for r in records if r["problem"] == prob.name]
        if not recs:
            continue
        p = log_dir / f"{safe_name(prob.name)}.log"
        total = sum(r["time"] for r in recs)
        write_atomic(p, experiment_log(prob.name, recs, sw.time_limit, sw.seed, total, date))
        logs.append(p)
    db_tmp = out / ".sweep.db.tmp"
    try:
        write_database(db_tmp, logs)
        os.replace(db_tmp, out / "sweep.db")
    finally:
        db_tmp.unlink(missing_ok=True)
    configs = []
    for b in sw.blocks:
        configs += [sweep_mod.config_name(b.label, c) for c in b.configs()]
    plots = parameter_plots(records, {k: v for k, v in sw.swept().items() if v}, out / "plots", sw.time_limit)
    where = f"the Dask scheduler {scheduler}" if scheduler else f"{workers} {executor} worker(s)"
    lines = [
        f"# Sweep `{sw.name}`",
        "",
        sw.description,
        "",
        f"`rx200-opt bench sweep {sw.path}`: {len(records)} cells ({len(configs)} configurations x "
        f"{len(sw.problems)} problems x {sw.runs} runs), seed {sw.seed}; budget {_budgets(records)} collision "
        f"checks per planning call ({_budget_origin(sw)}), wall-clock cap {_caps(records)} s as a safety net; "
        f"{elapsed:.0f} s on {where}, {started.strftime('%Y-%m-%d %H:%M')} UTC, {cpu_info()} "
        f"({socket.gethostname()}, {os.cpu_count()} cores; the load is in the block above).",
        "",
        *nondeterministic(records),
        "",
        "Planning time is the planner's time to its first path (failures: to the end of their budget); "
        "lengths and waypoints are medians over solved runs, of the returned path (the project's "
        "smoothing, or OMPL's simplifier for OMPL's planners) and of the planner's raw path. Brackets: "
        "bootstrap 95 % intervals of the median. Check cost: time inside the collision checker per "
        "checked configuration.",
        *tables(records, configs, sw.time_limit),
        "",
        "Plots: " + (", ".join(f"`plots/{p.name}`" for p in plots) or "(no swept parameter)") + ".",
        "Files: `records.json` (every cell), `ompl/*.log` (OMPL benchmark logs), `sweep.db` (their "
        "SQLite database for Planner Arena).",
    ]
    write_atomic(out / "results.md", header(run) + "\n".join(lines) + "\n")


def _budgets(records: list[dict]) -> str:
    values = sorted({r["max_checks"] for r in records if r.get("max_checks")})
    return ", ".join(str(v) for v in values) or "no"


def _caps(records: list[dict]) -> str:
    values = sorted({r["wall_clock_cap"] for r in records if r.get("wall_clock_cap")})
    return ", ".join(f"{v:.3g}" for v in values) or "none"


def _budget_origin(sw) -> str:
    if sw.max_checks == sweep_mod.checks_for(sw.time_limit):
        return (f"time_limit {sw.time_limit} s at the reference {1e6 * sweep_mod.REFERENCE_CHECK_COST:g} us per "
                "check")  # fmt: skip
    return "the file's max_checks"


def main(args) -> int:
    """The ``bench sweep`` command (arguments parsed by ``rx200_opt.cli``)."""
    res = run_sweep(args.sweep, args.executor, args.workers, args.scheduler, args.out, args.resume)
    print(f"{res['ran']} cells run, {res['skipped']} resumed, in {res['elapsed']:.1f} s; results in "
          f"{res['out'] / 'results.md'}")  # fmt: skip
    return 0
