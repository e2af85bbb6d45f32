"""The timing stage reads one way: its modules import each other without cycles and a path's calls go down.

``time_path`` hands a path to its method's module, which goes down to the shared pieces (solver,
sampling, validation) and back; no module calls back up into one that imports it, and on the
README's example path no module is entered more than twice (issue 23's goal). These tests read the
package's imports (anywhere in a module, function bodies included) and follow real paths through
the stage with :func:`sys.setprofile`. ``benchmarks/timing_layers.py`` measures the same
transitions in full (stays, entries, returns per module).
"""

import ast
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import rx200_opt.timing
from rx200_opt import Block, CollisionChecker, Robot, Scene, ik, plan, time_path
from rx200_opt.timing import Limits

PACKAGE = Path(rx200_opt.timing.__file__).parent
PREFIX = "rx200_opt.timing"

#: A sweep with the arm stretched out: with 150 g in the gripper the servos' torques slow it.
REACH = np.array([[-1.2, 0.9, -0.6, 0.3, 0.0], [0.0, 1.1, -0.9, 0.5, 1.0], [1.2, 0.9, -0.6, 0.3, 0.0]])


def _imports() -> tuple[dict[str, set[str]], list[tuple[str, str]]]:
    """Each timing module's imports of other timing modules, and the private names imported across them.

    Imports anywhere count: at the top, in function bodies and the lazy ones (``LazyModule``).
    """
    graph: dict[str, set[str]] = {}
    private: list[tuple[str, str]] = []
    for path in sorted(PACKAGE.glob("*.py")):
        name = PREFIX if path.stem == "__init__" else f"{PREFIX}.{path.stem}"
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(PREFIX):
                for alias in node.names:
                    if (PACKAGE / f"{alias.name}.py").exists():
                        found.add(f"{node.module}.{alias.name}")
                    else:
                        found.add(node.module)
                        if alias.name.startswith("_"):
                            private.append((name, f"{node.module}.{alias.name}"))
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith(PREFIX)}
            elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "__import__":
                private.append((name, "__import__"))
            elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "LazyModule":
                target = getattr(node.args[0], "value", "")  # imported on first use: an import all the same
                if target.startswith(PREFIX):
                    found.add(target)
        graph[name] = found - {name, PREFIX}
    return graph, private


def _reach(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = list(graph[start])
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return seen


def _calls_between_modules(fn) -> Counter:
    """How often code of each timing module was called from another one (or from outside, None) while ``fn`` ran.

    Keys ``(caller, callee)``: the callee a timing module, the caller the timing module running
    nearest below it on the stack (None when none is).
    """
    calls: Counter = Counter()
    stack: list[str | None] = []

    def profile(frame, event, arg):
        if event == "call":
            name = frame.f_globals.get("__name__", "")
            module = name if name.startswith(PREFIX + ".") else None
            caller = next((m for m in reversed(stack) if m), None)
            stack.append(module)
            if module and module != caller:
                calls[(caller, module)] += 1
        elif event == "return" and stack:
            stack.pop()

    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return calls


def _cross_module_calls(fn) -> set[tuple[str, str]]:
    """The (caller, callee) pairs of timing modules whose functions called each other while ``fn`` ran."""
    return {(a, b) for a, b in _calls_between_modules(fn) if a is not None}


def test_timing_modules_import_each_other_without_cycles_or_private_names():
    graph, private = _imports()
    assert len(graph) >= 10  # the stage's modules were read
    cycles = [m for m in graph if m in _reach(graph, m)]
    assert not cycles, f"import cycles through {cycles}"
    assert not private, f"private names imported across modules: {private}"


@pytest.fixture(scope="module")
def around_a_block():
    """Three collision-free waypoints from one top-down grasp to another over a block between them."""
    robot = Robot()
    scene = Scene([Block("a", (-0.100, 0.225, 0.019)), Block("b", (0.100, 0.225, 0.019), yaw=0.3),
                   Block("between", (0.0, 0.25, 0.019))])  # fmt: skip
    checker = CollisionChecker(robot, scene)
    q_a = ik.top_down(robot, (-0.100, 0.225, 0.079), yaw=0.0)[0].q
    q_b = ik.top_down(robot, (0.100, 0.225, 0.079), yaw=0.3, q0=q_a)[0].q
    q_m = ik.top_down(robot, (0.0, 0.20, 0.16), yaw=0.0, q0=q_a)[0].q
    return np.array([q_a, q_m, q_b]), checker


@pytest.mark.parametrize("method", ["optimal", "blended", "rest", "fixed"])
def test_a_path_through_time_path_only_calls_down_the_imports(method, around_a_block):
    """No call from a timing module reaches one that imports it: no callbacks, no calls up the layers."""
    W, checker = around_a_block
    graph, _ = _imports()
    seen = _cross_module_calls(lambda: time_path(W, checker=checker, method=method, payload=0.15))
    seen |= _cross_module_calls(lambda: time_path(REACH, Limits.default(checker.robot, payload=0.15), method=method))
    assert (f"{PREFIX}.path_timing", f"{PREFIX}.limits") in seen  # the trace saw the stage
    up = sorted((a, b) for a, b in seen if a in _reach(graph, b))
    assert not up, f"calls against the imports: {up}"
    # and every call goes to a module the caller imports (directly or through others)
    unknown = sorted((a, b) for a, b in seen if b not in _reach(graph, a))
    assert not unknown, f"calls to modules the caller does not import: {unknown}"


@pytest.fixture(scope="module")
def readme_example():
    """The README's example: the planned path between top-down grasps over two blocks, and its checker."""
    robot = Robot()
    scene = Scene([Block("red_1", (-0.100, 0.225, 0.019)), Block("blue_1", (0.100, 0.225, 0.019), yaw=0.3)])
    checker = CollisionChecker(robot, scene)
    q_a = ik.top_down(robot, (-0.100, 0.225, 0.079), yaw=0.0)[0].q
    q_b = ik.top_down(robot, (0.100, 0.225, 0.079), yaw=0.3, q0=q_a)[0].q
    return plan(checker, q_a, q_b, seed=0), checker


#: The modules each method's path goes down to on the README's example (besides path_timing and limits).
DOWN_TO = {
    "optimal": ("optimal", "blend", "ruckig_segments", "validation", "torques", "sampling"),
    "blended": ("blend", "ruckig_segments", "validation", "torques", "sampling"),
    "rest": ("rest", "ruckig_segments", "validation", "torques", "sampling"),
    "fixed": ("rest", "ruckig_segments", "validation", "torques", "sampling"),
}


@pytest.mark.parametrize("method", sorted(DOWN_TO))
def test_the_readme_path_enters_no_timing_module_more_than_twice(method, readme_example):
    """Issue 23's goal: from time_path to the method's module and down, each module entered at most twice.

    For every method: ``rest`` and ``fixed`` are checked whole by ``validate``, which samples the
    trajectory in one call and hands the torque samples to the torque checks.
    """
    path, checker = readme_example
    time_path(path, checker=checker, method=method)  # compiles the kernels and imports what is lazy
    traj = None

    def run():
        nonlocal traj
        traj = time_path(path, checker=checker, method=method)

    calls = _calls_between_modules(run)
    entries = Counter()
    for (_, callee), n in calls.items():
        entries[callee] += n
    assert traj is not None and traj.duration > 0.0
    assert entries[f"{PREFIX}.path_timing"] == 1  # entered once, from outside the stage
    assert {f"{PREFIX}.{m}" for m in DOWN_TO[method]} <= set(entries)
    over = {m: n for m, n in entries.items() if n > 2}
    assert not over, f"timing modules entered more than twice: {over}"
