"""A parameter sweep read from a TOML file: planners x parameter values x problems x runs, as cells.

The format (more keys are fine where noted)::

    [sweep]
    name = "report_tuning"                  # optional; the file's stem by default
    problems = ["open_board", "towers"]     # problem specs (rx200_opt.bench.problems.resolve)
    runs = 10
    time_limit = 1.0                        # budget per planning call [s at the reference cost per check]
    seed = 0
    # max_checks = 300000                   # optional: the budget in collision checks (overrides time_limit's)
    # wall_clock_cap = 60.0                 # optional: the safety net [s] (default 60 x the budget's seconds)

    [[planner]]
    name = "rrt"                            # a plan() planner name
    label = "rrt"                           # optional: a name for this block in tables
    step_size = [0.05, 0.1, 0.2]            # a list is swept; a scalar is fixed
    goal_bias = [0.05, 0.1]

    [[planner]]
    name = "ompl:RRTConnect"
    range = [0.1, 0.3]

Parameters are ``plan()`` options (``maxiter``, ``smooth``, ``shorten``, ``restarts``, ...), the
planner's own constructor options (``step``, ``goal_bias``, ``reach``, ... for the project's; ``range``,
``simplify``, ``cost_threshold``, ``motions`` for OMPL's), the aliases ``step_size`` (the project's
``step``) and, for OMPL, ``goal_bias`` (``setGoalBias``) or any OMPL setter name in CamelCase
(``GoalBias``, ``Range``, ``MaxNearestNeighbors``: ``settings={"Name": value}``). OMPL planners get
OMPL's simplifier and no project smoothing (``simplify = true, smooth = false``) unless the block
says otherwise.

Every cell (a planner block, one value per swept parameter, a problem, a run) has a seed derived
from the sweep's seed and the cell's content (SHA-256), and a deterministic budget: ``max_checks``
collision checks, by default ``time_limit / REFERENCE_CHECK_COST`` (what ``time_limit`` seconds of
planning check on this machine, idle). A planner then stops after the same check whatever machine,
executor, worker or load runs it, so the results do not depend on any of them, anytime planners and
failures included. A wall-clock cap (``wall_clock_cap``, default ``WALL_CLOCK_FACTOR`` times the
budget's seconds) stays only as a safety net: a cell it cuts short is recorded with
``"deterministic": false`` (``stopped_by = "time"``), as are the cells of planners that time their
own phases (OMPL's PRM), and the tables count them. A block may sweep ``max_checks`` itself.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from rx200_opt.bench.problems import BenchProblem, resolve
from rx200_opt.errors import BenchmarkError, InputError, PlanningError

#: Keys of the [sweep] table and their defaults (None: required).
SWEEP_KEYS = {"name": "", "problems": None, "runs": 10, "time_limit": 1.0, "seed": 0, "description": "",
              "max_checks": None, "wall_clock_cap": None}  # fmt: skip

#: Planning time per collision check on this machine, idle [s]: a sweep's ``time_limit`` becomes a
#: budget of ``round(time_limit / REFERENCE_CHECK_COST)`` checks. Measured by
#: benchmarks/check_cost.py (median over the planner benchmark's planners and the tuned problems;
#: benchmarks/results/check_cost.md). Fixed here, never re-measured at run time: a sweep's budget must
#: not depend on the machine that runs it.
REFERENCE_CHECK_COST = 3.0e-6

#: The default wall-clock cap of a cell, as a multiple of its budget's seconds at the reference cost:
#: generous, so that only a hung or extremely loaded worker reaches it: on a shared machine a planner's
#: time per check can be many times the reference (the check cost column of a sweep's ``results.md``).
WALL_CLOCK_FACTOR = 60.0


def checks_for(seconds: float) -> int:
    """The check budget of ``seconds`` of planning at :data:`REFERENCE_CHECK_COST` (at least 1)."""
    return max(1, round(seconds / REFERENCE_CHECK_COST))


#: Aliases of sweep parameters: the issue's names for the project's planners' options.
ALIASES = {"step_size": "step"}


@dataclass(frozen=True)
class PlannerBlock:
    """One ``[[planner]]`` table: a planner name, fixed parameters and swept ones (in file order)."""

    index: int
    name: str
    label: str
    fixed: tuple[tuple[str, object], ...]
    swept: tuple[tuple[str, tuple], ...]

    def configs(self) -> list[tuple[tuple[str, object], ...]]:
        """Every combination of the swept values, each with the fixed ones: ((key, value), ...)."""
        keys = [k for k, _ in self.swept]
        out = []
        for values in itertools.product(*(v for _, v in self.swept)):
            out.append(tuple(self.fixed) + tuple(zip(keys, values, strict=True)))
        return out


@dataclass(frozen=True)
class Cell:
    """One planning call of a sweep.

    Attributes:
        key: Unique content key (block label, parameters, problem, run, budget, sweep seed).
        planner: ``plan()`` planner name.
        label: The planner block's label.
        params: The sweep parameters of this cell ((key, value), ...), as written in the file.
        problem: The problem.
        run: Run index 0 .. runs-1.
        seed: The derived seed of this cell.
        time_limit: The sweep's ``time_limit`` [s].
        max_checks: The cell's deterministic budget of collision checks.
        wall_clock_cap: The wall-clock safety net [s].
    """

    key: str
    planner: str
    label: str
    params: tuple[tuple[str, object], ...]
    problem: BenchProblem
    run: int
    seed: int
    time_limit: float
    max_checks: int = 0
    wall_clock_cap: float = math.inf

    @property
    def cell_id(self) -> str:
        """A file-name-safe digest of :attr:`key`."""
        return hashlib.sha256(self.key.encode()).hexdigest()[:20]

    @property
    def config(self) -> str:
        """The planner configuration's name: label and parameters, e.g. ``rrt[goal_bias=0.1,step_size=0.1]``."""
        return config_name(self.label, self.params)

    def plan_kwargs(self) -> dict:
        """``plan()`` keyword options of this cell (its budget; a swept ``max_checks`` overrides it)."""
        return {"max_checks": self.max_checks} | plan_options(self.planner, self.params)

    @property
    def budget(self) -> int:
        """The check budget ``plan()`` gets: the block's ``max_checks`` when it sets one, else the sweep's."""
        return int(self.plan_kwargs()["max_checks"])


def config_name(label: str, params) -> str:
    """``label[k=v,...]`` (parameters as written), or the label alone without parameters."""
    if not params:
        return label
    return f"{label}[{','.join(f'{k}={_fmt(v)}' for k, v in params)}]"


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(v)
    return str(v)


def derive_seed(sweep_seed: int, key: str) -> int:
    """A seed in [0, 2**31) from the sweep's seed and a cell key (SHA-256; order- and executor-free)."""
    digest = hashlib.sha256(f"{int(sweep_seed)}|{key}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def plan_options(planner: str, params) -> dict:
    """The ``plan()`` keywords of a planner and its sweep parameters (aliases and OMPL settings resolved)."""
    opts: dict = {"simplify": True, "smooth": False} if planner.startswith("ompl:") else {}
    settings: dict = {}
    for key, value in params:
        if planner.startswith("ompl:"):
            if key == "goal_bias":
                settings["GoalBias"] = value
                continue
            if key[:1].isupper():
                settings[key] = value
                continue
        opts[ALIASES.get(key, key) if not planner.startswith("ompl:") else key] = value
    if settings:
        opts["settings"] = settings
    return opts


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep file."""

    name: str
    path: str
    problems: tuple[BenchProblem, ...]
    problem_specs: tuple[str, ...]
    runs: int
    time_limit: float
    seed: int
    blocks: tuple[PlannerBlock, ...]
    description: str = ""
    max_checks: int = 0
    wall_clock_cap: float | None = None

    def cap_for(self, max_checks: int) -> float:
        """The wall-clock cap [s] of a cell with budget ``max_checks``: the file's, or the default."""
        if self.wall_clock_cap is not None:
            return self.wall_clock_cap
        return WALL_CLOCK_FACTOR * max_checks * REFERENCE_CHECK_COST

    def cells(self) -> list[Cell]:
        """Every cell, interleaved: for each problem and run, every configuration in turn.

        Executors start cells in this order, so a burst of machine load falls on every planner
        configuration alike (the results themselves do not depend on the order).
        """
        out = []
        for prob in self.problems:
            for run in range(self.runs):
                for block in self.blocks:
                    for params in block.configs():
                        key = json.dumps(
                            [block.label, block.name, [list(p) for p in params], prob.name, prob.world, run,
                             self.time_limit, self.max_checks],
                            sort_keys=True,
                            default=str,
                        )  # fmt: skip
                        cell = Cell(
                            key,
                            block.name,
                            block.label,
                            params,
                            prob,
                            run,
                            derive_seed(self.seed, key),
                            self.time_limit,
                            self.max_checks,
                        )
                        out.append(replace(cell, wall_clock_cap=self.cap_for(cell.budget)))
        return out

    def swept(self) -> dict[str, list[str]]:
        """Swept parameter names per block label."""
        return {b.label: [k for k, _ in b.swept] for b in self.blocks}


def load(path: str | Path) -> Sweep:
    """Read and validate a sweep file; nothing runs and nothing is written.

    Raises:
        BenchmarkError: A missing or unreadable file, malformed TOML, a missing or mistyped key, an
            unknown planner, parameter or problem; the message names the file and the key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise BenchmarkError(f"cannot read sweep file {path}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise BenchmarkError(f"{path}: malformed TOML: {exc}") from exc
    return from_dict(data, str(path))


def from_dict(data: dict, source: str = "<sweep>") -> Sweep:
    """Validate a sweep given as the TOML's dict (see :func:`load`)."""
    unknown_top = sorted(set(data) - {"sweep", "planner"})
    if unknown_top:
        raise BenchmarkError(f"{source}: unknown table {unknown_top[0]!r}; a sweep file has [sweep] and [[planner]]")
    head = data.get("sweep")
    if not isinstance(head, dict):
        raise BenchmarkError(f"{source}: missing the [sweep] table (problems, runs, time_limit, seed)")
    for key in head:
        if key not in SWEEP_KEYS:
            raise BenchmarkError(f"{source}: [sweep] has an unknown key {key!r}; keys: {', '.join(SWEEP_KEYS)}")
    if "problems" not in head:
        raise BenchmarkError(f"{source}: [sweep] needs 'problems' (a list of problem set names, specs or paths)")
    specs = head["problems"]
    if not isinstance(specs, list) or not specs:
        raise BenchmarkError(f"{source}: [sweep] problems must be a non-empty list of strings, got {specs!r}")
    runs = head.get("runs", SWEEP_KEYS["runs"])
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise BenchmarkError(f"{source}: [sweep] runs must be an integer >= 1, got {runs!r}")
    tl = head.get("time_limit", SWEEP_KEYS["time_limit"])
    if isinstance(tl, bool) or not isinstance(tl, int | float) or not math.isfinite(tl) or tl <= 0:
        raise BenchmarkError(f"{source}: [sweep] time_limit must be a number > 0 [s], got {tl!r}")
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BenchmarkError(f"{source}: [sweep] seed must be an integer >= 0, got {seed!r}")
    max_checks = head.get("max_checks")
    if max_checks is None:
        max_checks = checks_for(float(tl))
    elif isinstance(max_checks, bool) or not isinstance(max_checks, int) or not 1 <= max_checks <= 2**31 - 1:
        raise BenchmarkError(
            f"{source}: [sweep] max_checks must be an integer in [1, {2**31 - 1}] (collision checks per planning "
            f"call), got {max_checks!r}; or leave it out to use time_limit's"
        )
    cap = head.get("wall_clock_cap")
    if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int | float) or not math.isfinite(cap)
                            or cap <= 0):  # fmt: skip
        raise BenchmarkError(f"{source}: [sweep] wall_clock_cap must be a number of seconds > 0, got {cap!r}; "
                             "leave it out for the default")  # fmt: skip
    problems: list[BenchProblem] = []
    for k, spec in enumerate(specs):
        problems += resolve(spec, key=f"{source}: [sweep] problems[{k}]")
    names = [p.name for p in problems]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BenchmarkError(f"{source}: [sweep] problems name {dup[0]!r} twice; list each problem set once")
    raw_blocks = data.get("planner")
    if not isinstance(raw_blocks, list) or not raw_blocks:
        raise BenchmarkError(f"{source}: needs at least one [[planner]] table with a 'name'")
    blocks = [_block(i, b, source) for i, b in enumerate(raw_blocks)]
    labels = [config_name(b.label, c) for b in blocks for c in b.configs()]
    dup = sorted({n for n in labels if labels.count(n) > 1})
    if dup:
        raise BenchmarkError(f"{source}: planner configuration {dup[0]!r} appears twice; give the blocks labels")
    name = head.get("name") or Path(source).stem
    return Sweep(str(name), source, tuple(problems), tuple(specs), runs, float(tl), seed, tuple(blocks),
                 str(head.get("description", "")), int(max_checks), None if cap is None else float(cap))  # fmt: skip


def _block(i: int, raw, source: str) -> PlannerBlock:
    where = f"{source}: [[planner]] #{i + 1}"
    if not isinstance(raw, dict) or not isinstance(raw.get("name"), str):
        raise BenchmarkError(f"{where}: needs a 'name' (a planner such as 'rrt', 'rrt_connect', 'ompl:RRTConnect')")
    from rx200_opt.planning.registry import planner_class, planner_names

    name = raw["name"]
    if name.startswith("ompl:"):
        if name not in planner_names():
            raise BenchmarkError(f"{where}: unknown planner {name!r}; planners: {', '.join(planner_names())}")
    else:
        try:
            planner_class(name)  # a registered name, an installed plugin or "module:Class", imported here
        except (InputError, PlanningError) as exc:
            raise BenchmarkError(f"{where}: {exc}") from exc
    where = f"{where} ({name})"
    label = str(raw.get("label", name))
    fixed, swept = [], []
    for key, value in raw.items():
        if key in ("name", "label"):
            continue
        if isinstance(value, list):
            if not value:
                raise BenchmarkError(f"{where}: parameter {key!r} sweeps an empty list")
            swept.append((key, tuple(value)))
        elif isinstance(value, dict):
            raise BenchmarkError(f"{where}: parameter {key!r} must be a value or a list of values, got a table")
        else:
            fixed.append((key, value))
    block = PlannerBlock(i, name, label, tuple(fixed), tuple(swept))
    for params in block.configs():
        _check_params(name, params, where)
    return block


def _check_params(planner: str, params, where: str) -> None:
    """Construct the planner with the cell's options: an unknown or invalid parameter names its key."""
    from rx200_opt.planning import PLAN_OPTIONS, make_planner

    opts = plan_options(planner, params)
    planner_opts = {k: v for k, v in opts.items() if k not in PLAN_OPTIONS}
    try:
        make_planner(planner, **planner_opts)
    except PlanningError as exc:  # a plugin's constructor that raised: named
        raise BenchmarkError(f"{where}: {exc}") from exc
    except InputError as exc:
        bad = next((k for k, _ in params if k in str(exc) or ALIASES.get(k, k) in str(exc)), None)
        named = f"parameter {bad!r}" if bad else "a parameter"
        raise BenchmarkError(f"{where}: {named}: {exc}") from exc
    for key, value in params:
        if ALIASES.get(key, key) in PLAN_OPTIONS:
            _check_plan_option(ALIASES.get(key, key), value, where)


def _check_plan_option(key: str, value, where: str) -> None:
    from rx200_opt.inputs import as_count, as_scalar

    try:
        if key in ("maxiter", "shortcut_iterations", "restarts"):
            as_count(value, key)
        elif key == "max_checks":
            from rx200_opt.planning.budget import as_max_checks

            if as_max_checks(value) is None:
                raise InputError("max_checks must be a whole number of collision checks >= 1 in a sweep, got None")
        elif key in ("resolution", "check_resolution"):
            as_scalar(value, key, positive=True, unit="rad")
        elif not isinstance(value, bool):
            raise InputError(f"{key} must be true or false, got {value!r}")
    except InputError as exc:
        raise BenchmarkError(f"{where}: parameter {key!r}: {exc}") from exc
