"""Which modules of the timing stage a path passes through, in what order, and how often it comes back.

The timing stage is meant to read one way: :func:`rx200_opt.timing.time_path` hands a path to its
method's module, which goes down to the shared pieces (solver, sampling, validation) and back. This
program follows a path through the stage with :func:`sys.setprofile` and counts, per module of
``rx200_opt.timing``:

- **stays**: maximal runs of execution in the module (arriving by a call or by a return), the
  measure issue 23 quotes; a module that calls three others in turn has four stays;
- **entries**: arrivals in the module by a call from another module of the stage;
- **returns**: stays in a module the path had already left (stays minus the modules visited);
- **calls against the imports**: calls from module A into module B where B imports A (directly or
  through other modules, at the top or inside a function): a callback or a call up the layers. In a
  stage that reads one way there are none;
- **entered through**: for each entry, the function (or method) of the module that was called, so
  that the entries of a search read as its steps (one ruckig problem, one segment version checked).

Calls outside the stage (numpy, ruckig, the collision checker, the compiled kernels) are not
transitions. The paths: the README's example (top-down grasps over two blocks, ``plan(seed=0)``)
with each method (``"optimal"``, ``"blended"``, ``"rest"`` and ``"fixed"``, the last two checked
whole by :func:`~rx200_opt.timing.validate`: issue 23's goal is judged on all four), and the
report's swap mission's seven motions (``blended``), for paths with interior waypoints: their blend
search enters the solver's and the checks' modules once per step, which the table of entry points
shows. The same program measures another checkout of the project
(``PYTHONPATH=/path/to/checkout python benchmarks/timing_layers.py --out ...``), which is how the
figures before the stage's restructuring were taken. Wall-clock time is not measured.

    python benchmarks/timing_layers.py            # writes benchmarks/results/timing_layers.md
    git archive a88f4f5 | tar -x -C /tmp/before   # another checkout, e.g. before the restructuring,
    python benchmarks/timing_layers.py --before /tmp/before --before-label a88f4f5  # side by side
"""

from __future__ import annotations

import argparse
import ast
import os
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import rx200_opt
from rx200_opt import Block, CollisionChecker, Robot, Scene, ik, plan
from rx200_opt.timing import time_path

PREFIX = "rx200_opt.timing."
#: The methods issue 23's goal is judged on, on the README's example.
GOAL_METHODS = ("optimal", "blended", "rest", "fixed")
RESULTS = Path(__file__).resolve().parent / "results"


@dataclass
class ModuleTrace:
    """The module transitions of one call: the sequence of stays and the calls between modules."""

    stays: list[tuple[str, str]] = field(default_factory=list)  # (module, "call" | "return")
    calls: Counter = field(default_factory=Counter)  # (caller module, callee module) -> count
    entry_points: Counter = field(default_factory=Counter)  # (module, function entered) -> count

    def per_module(self) -> dict[str, tuple[int, int]]:
        """Per module: (stays, entries)."""
        stays = Counter(m for m, _ in self.stays)
        entries = Counter(m for m, how in self.stays if how == "call")
        return {m: (stays[m], entries[m]) for m in stays}

    @property
    def returns(self) -> int:
        """Stays in a module already left before."""
        return len(self.stays) - len({m for m, _ in self.stays})


def trace(fn: Callable[[], object], prefix: str = PREFIX) -> ModuleTrace:
    """Run ``fn`` and record its transitions between the modules whose names start with ``prefix``."""
    out = ModuleTrace()
    stack: list[str | None] = []

    def current() -> str | None:
        return next((m for m in reversed(stack) if m), None)

    def profile(frame, event, arg) -> None:
        if event == "call":
            name = frame.f_globals.get("__name__", "")
            module = name if name.startswith(prefix) else None
            caller = current()
            stack.append(module)
            if module and module != caller:
                out.stays.append((module, "call"))
                out.entry_points[(module, entered(frame))] += 1
                if caller:
                    out.calls[(caller, module)] += 1
        elif event == "return" and stack:
            module = stack.pop()
            back = current()
            if module and back and back != module:
                out.stays.append((back, "return"))

    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return out


def entered(frame) -> str:
    """The name of the function a frame runs; a dataclass's generated ``__init__`` by its class's name."""
    name = frame.f_code.co_qualname
    if name.startswith("__create_fn__"):  # made by dataclasses: the instance is the first argument
        return f"{type(frame.f_locals.get('self')).__name__}.__init__"
    return name


def imports_of(package: Path, prefix: str = PREFIX) -> dict[str, set[str]]:
    """Each module of the stage's package and the stage's modules it imports (anywhere in its code)."""
    graph: dict[str, set[str]] = {}
    for path in sorted(package.glob("*.py")):
        name = prefix + path.stem if path.stem != "__init__" else prefix.rstrip(".")
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(prefix.rstrip(".")):
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    found.add(full if (package / f"{alias.name}.py").exists() else node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith(prefix)}
            elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "LazyModule" and node.args:
                found.add(getattr(node.args[0], "value", ""))  # imported on first use
        graph[name] = found - {name}
    return graph


def reaches(graph: dict[str, set[str]], start: str) -> set[str]:
    """The modules ``start`` imports, directly or through others."""
    seen: set[str] = set()
    todo = list(graph.get(start, ()))
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return seen


def against_imports(t: ModuleTrace, graph: dict[str, set[str]]) -> Counter:
    """The calls from A into B where B imports A: callbacks and calls up the layers."""
    return Counter({(a, b): c for (a, b), c in t.calls.items() if a in reaches(graph, b)})


def readme_example() -> tuple[np.ndarray, CollisionChecker]:
    """The README's example path and its checker."""
    robot = Robot()
    scene = Scene([Block("red_1", (-0.100, 0.225, 0.019)), Block("blue_1", (0.100, 0.225, 0.019), yaw=0.3)])
    checker = CollisionChecker(robot, scene)
    q_a = ik.top_down(robot, (-0.100, 0.225, 0.079), yaw=0.0)[0].q
    q_b = ik.top_down(robot, (0.100, 0.225, 0.079), yaw=0.3, q0=q_a)[0].q
    return np.asarray(plan(checker, q_a, q_b, seed=0).waypoints), checker


def swap_motions() -> list[tuple[np.ndarray, CollisionChecker]]:
    """The swap mission's seven motions (lift, planned transfer, descent), each with its scene's checker."""
    robot = Robot()
    a, b, c = (-0.100, 0.225), (0.100, 0.225), (0.250, 0.075)
    hover, lift = 0.06, 0.006

    def grasp(xy, z, q0):
        return np.asarray(ik.top_down(robot, (xy[0], xy[1], z), 0.0, q0)[0].q)

    scene = Scene.packaged("swap")
    zc = scene.blocks["red_1"].position[2]
    steps = [(None, None, a), ("red_1", a, c), (None, c, b), ("blue_1", b, a), (None, a, c), ("red_1", c, b),
             (None, b, None)]  # fmt: skip
    q = np.zeros(robot.nq)
    out = []
    for k, (carried, src, dst) in enumerate(steps):
        z0 = zc + lift if carried else zc
        if carried:
            scene.attach(carried)
        checker = CollisionChecker(robot, scene.copy())
        W = [q] if src is None else [grasp(src, z0, q), grasp(src, zc + hover, q)]
        goal = np.zeros(robot.nq) if dst is None else grasp(dst, zc + hover, W[-1])
        W += list(plan(checker, W[-1], goal, seed=k, time_limit=1.0).waypoints[1:])
        if dst is not None:
            W.append(grasp(dst, z0, W[-1]))
        out.append((np.array(W), checker))
        if carried:
            scene.detach(position=(dst[0], dst[1], zc), yaw=0.0)
        q = W[-1] if not carried else grasp(dst, zc, W[-1])
    return out


def measure(label: str, W: np.ndarray, checker: CollisionChecker, method: str, graph) -> dict:
    """One path's transitions (after a warm-up call that compiles and caches)."""
    time_path(W, checker=checker, method=method)
    t = trace(lambda: time_path(W, checker=checker, method=method))
    per = t.per_module()
    up = against_imports(t, graph)
    return {"label": label, "method": method, "K": len(W), "stays": len(t.stays), "modules": len(per),
            "returns": t.returns, "per": per, "up": up, "sequence": t.stays, "through": t.entry_points}  # fmt: skip


def short(m: str) -> str:
    return m.removeprefix(PREFIX)


def tables(rows: list[dict]) -> list[str]:
    out = ["| path | method | waypoints | stays | modules | returns | calls against the imports | most entries |",
           "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        worst = max(r["per"].items(), key=lambda kv: kv[1][1])
        out.append(f"| {r['label']} | {r['method']} | {r['K']} | {r['stays']} | {r['modules']} | {r['returns']} | "
                   f"{sum(r['up'].values())} | {short(worst[0])} {worst[1][1]} |")  # fmt: skip
    for r in rows[:4]:
        over = sorted((short(m), e) for m, (_, e) in r["per"].items() if e > 2)
        goal = "issue 23's goal is none" if r["method"] in GOAL_METHODS else "outside the goal's methods"
        out += ["", f"{r['label']}, `{r['method']}`: modules entered more than twice ({goal}): "
                + (", ".join(f"{m} ({e})" for m, e in over) or "none") + "."]  # fmt: skip
    for r in rows[:4]:
        out += ["", f"### {r['label']}, `{r['method']}`: per module (stays / entries)", "",
                "| module | stays | entries |", "|---|---|---|"]  # fmt: skip
        out += [f"| {short(m)} | {s} | {e} |" for m, (s, e) in sorted(r["per"].items(), key=lambda kv: -kv[1][0])]
        if r["up"]:
            up = ", ".join(f"{short(a)} -> {short(b)} ({c})" for (a, b), c in sorted(r["up"].items()))
            out += ["", f"Calls against the imports: {up}"]
        out += ["", "The sequence of stays (`^`: arrived by a return):", "",
                "    " + " > ".join(short(m) + ("" if how == "call" else "^") for m, how in r["sequence"])]  # fmt: skip
    return out + steps(rows[4:])


def steps(rows: list[dict]) -> list[str]:
    """The searches' entries per step: for each path, the modules entered more than twice and through what."""
    if not rows:
        return []
    out = ["", "### The blend search's steps: the modules a swap motion enters more than twice, and through what", "",
           "Each entry is one step of the blend search (one ruckig problem, one set of joints' own "
           "durations, one version of a segment screened, one round's fine checks) or, in a step "
           "that fails, the report of its violations (`collisions`; in a checkout whose `sampling` builds "
           "them, one entry per run and per violation: `runs`, `Violation`); by the function entered "
           "(`x N`: N entries).", "",
           "| path | module | entries | entered through |", "|---|---|---|---|"]  # fmt: skip
    for r in rows:
        for m, (_, e) in sorted(r["per"].items(), key=lambda kv: -kv[1][1]):
            if e > 2:
                through = sorted(((f, c) for (mm, f), c in r["through"].items() if mm == m), key=lambda fc: -fc[1])
                text = ", ".join(f"`{f}` x {c}" for f, c in through)
                out.append(f"| {r['label']} | {short(m)} | {e} | {text} |")
    return out


def before(args: argparse.Namespace) -> list[str]:
    """This program's tables for another checkout (run in a process of its own with that checkout first on the path)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "before.md"
        cmd = [sys.executable, __file__, "--out", str(out)] + (["--no-swap"] if args.no_swap else [])
        env = {**os.environ, "PYTHONPATH": str(args.before.resolve())}
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        text = out.read_text()
    body = text[text.index("| path |") :].rstrip("\n").splitlines()
    return [line.replace("### ", "#### ") for line in body]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "timing_layers.md")
    ap.add_argument("--no-swap", action="store_true", help="the README's example only")
    ap.add_argument("--before", type=Path, help="another checkout of the project to measure the same way")
    ap.add_argument("--before-label", default="", help="what the other checkout is (e.g. its commit)")
    args = ap.parse_args(argv)
    provenance = None
    try:  # the results header of the project (absent in checkouts older than it)
        from rx200_opt.bench.provenance import capture, header

        provenance = capture(["benchmarks/timing_layers.py", "rx200_opt/timing"])
    except ImportError:
        header = None
    graph = imports_of(Path(rx200_opt.__file__).parent / "timing")
    W, checker = readme_example()
    rows = [measure("README example", W, checker, m, graph) for m in GOAL_METHODS]
    if not args.no_swap:
        for k, (Wk, ck) in enumerate(swap_motions()):
            rows.append(measure(f"swap motion {k}", Wk, ck, "blended", graph))
    lines = ["# The timing stage's module transitions along a path", "",
             f"Package measured: `{Path(rx200_opt.__file__).parent}`. Produced by `benchmarks/timing_layers.py` "
             "(its docstring defines stays, entries, returns and calls against the imports).", ""]  # fmt: skip
    lines += tables(rows)
    if args.before is not None:
        lines += ["", f"## The same paths in {args.before_label or args.before}", "", *before(args)]
    text = "\n".join(lines) + "\n"
    if provenance is not None and header is not None:
        text = header(provenance) + text
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
