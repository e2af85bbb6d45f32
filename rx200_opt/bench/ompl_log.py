"""OMPL's benchmark log format and its SQLite database (the one Planner Arena reads), for sweep records.

The project's planners do not run inside ``ompl.tools.Benchmark``, so the log is written here in
OMPL's format (one experiment per problem, one planner entry per planner configuration, one line per
run); the database is then made by OMPL's own reader (``ompl.tools.readBenchmarkLog``, which adds a
column to its ``runs`` table for every run property) and ``computeViews``. Each run carries the sweep
parameters as properties ``param_<name>``, so the database has one row per cell with the parameters
as columns, beside OMPL's standard ones (time, solved, status, solution length, simplified solution
length, ...).
"""

from __future__ import annotations

import contextlib
import io
import math
import platform
import re
import socket
from pathlib import Path

#: OMPL's PlannerStatus values, in its enum order (the log's ``status`` enum).
STATUS = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Abort",
    "Infeasible",
)

#: Standard run properties: (name, type, value from a record).
PROPERTIES = (
    ("time", "REAL", lambda r: r["plan_time"]),
    ("solved", "BOOLEAN", lambda r: int(r["solved"])),
    ("status", "ENUM", lambda r: 6 if r["solved"] else 4),
    ("approximate solution", "BOOLEAN", lambda r: 0),
    ("correct solution", "BOOLEAN", lambda r: int(r["solved"])),
    ("solution length", "REAL", lambda r: r["raw_length"]),
    ("simplified solution length", "REAL", lambda r: r["length"]),
    ("simplification time", "REAL", lambda r: r["smooth_time"]),
    ("solution segments", "INTEGER", lambda r: max(r["raw_waypoints"] - 1, 0)),
    ("simplified solution segments", "INTEGER", lambda r: max(r["waypoints"] - 1, 0)),
    ("graph states", "INTEGER", lambda r: r["nodes"]),
    ("collision checks", "INTEGER", lambda r: r["plan_checks"]),
    ("collision check time", "REAL", lambda r: r["plan_check_time"]),
    ("total time", "REAL", lambda r: r["time"]),
    ("seed", "INTEGER", lambda r: r["seed"]),
    ("run", "INTEGER", lambda r: r["run"]),
)


def cpu_info() -> str:
    """The CPU model name (from /proc/cpuinfo), or the platform's processor string."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def log_planner_name(config: str, planner: str) -> str:
    """OMPL-style planner name of a configuration: ``geometric_RRTConnect[...]`` or ``rx200_rrt[...]``."""
    rest = config[len(config.split("[")[0]) :]
    base = f"geometric_{planner[5:]}" if planner.startswith("ompl:") else f"rx200_{planner}"
    label = config.split("[")[0]
    if label != planner:
        base += f"_{label.split(':')[-1]}"
    return base + rest


def _ptype(v) -> str:
    if isinstance(v, bool):
        return "BOOLEAN"
    if isinstance(v, int):
        return "INTEGER"
    if isinstance(v, float):
        return "REAL"
    return "TEXT"


def _pval(v) -> str:
    if isinstance(v, bool):
        return str(int(v))
    return str(v).replace(";", ",")


def safe_name(text: str) -> str:
    """A file-name-safe form of a problem name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def experiment_log(problem: str, records: list[dict], time_limit: float, seed: int, total: float, date: str) -> str:
    """One experiment (one problem) in OMPL's benchmark log format."""
    import ompl

    version = getattr(ompl, "__version__", None) or "2.0.1"
    configs = sorted({(r["config"], r["planner"]) for r in records})
    params = sorted({k for r in records for k in r["params"]})
    ptypes = {k: next(_ptype(r["params"][k]) for r in records if k in r["params"]) for k in params}
    runs_per = max((sum(1 for r in records if r["config"] == c) for c, _ in configs), default=0)
    lines = [
        f"OMPL version {version}",
        f"Experiment {safe_name(problem)}",
        "0 experiment properties",
        f"Running on {socket.gethostname()}",
        f"Starting at {date}",
        "<<<|",
        f"rx200-opt sweep problem {problem}; planners through rx200_opt.planning.plan on the project's "
        "collision checker, every motion checked every 0.005 rad",
        "|>>>",
        "<<<|",
        cpu_info(),
        "|>>>",
        f"{seed} is the random seed",
        f"{time_limit} seconds per run",
        "4096 MB per run",
        f"{runs_per} runs per planner",
        f"{total:.3f} seconds spent to collect the data",
        "1 enum types",
        "status|" + "|".join(STATUS),
        f"{len(configs)} planners",
    ]
    for config, planner in configs:
        runs = sorted((r for r in records if r["config"] == config), key=lambda r: r["run"])
        settings = sorted(runs[0]["params"].items())
        lines.append(log_planner_name(config, planner))
        lines.append(f"{len(settings)} common properties")
        lines += [f"{k} = {_pval(v)}" for k, v in settings]
        lines.append(f"{len(PROPERTIES) + len(params)} properties for each run")
        lines += [f"{name} {kind}" for name, kind, _ in PROPERTIES]
        lines += [f"param_{k} {ptypes[k]}" for k in params]
        lines.append(f"{len(runs)} runs")
        for r in runs:
            vals = []
            for _, _, get in PROPERTIES:
                v = get(r)
                vals.append("" if isinstance(v, float) and not math.isfinite(v) else f"{v}")
            vals += [_pval(r["params"][k]) if k in r["params"] else "" for k in params]
            lines.append("; ".join(vals) + "; ")
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_database(db: Path, logs: list[Path]) -> None:
    """OMPL's SQLite database of ``logs`` at ``db`` (replaced), via OMPL's reader."""
    from ompl.tools import computeViews, readBenchmarkLog

    db.unlink(missing_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):  # the reader prints a line per file and planner
        readBenchmarkLog(str(db), [str(p) for p in logs], "")
        computeViews(str(db), False)
