"""The project's own planners: the report's RRT and a bidirectional RRT-Connect, in joint space.

Both grow trees of joint configurations (report section II.C.2, Algorithm 1):

- ``random_config``: uniform inside the URDF joint limits, or a goal with probability
  ``goal_bias`` (the report's 10 %);
- ``nearest_neighbor``: Euclidean distance in joint space, the report's ``d = ||p - q||``;
- ``extend_tree``: steps of ``step`` = 0.1 rad from the nearest node toward the sample, each step
  *Advanced* when its motion is free, repeated until the sample is *Reached* or the tree is
  *Trapped* by a collision (:meth:`MotionChecker.advance`).

Where the report checks the new node only, every motion here is checked densely (at most 0.005 rad
between checked configurations), and all of an extension's motions go to the checker in a few
batched calls. The nearest neighbour is a vectorised numpy scan over the tree's node array: the
trees stay at a few thousand nodes at most, where one scan costs less than rebuilding a
``scipy.spatial.cKDTree`` after every insertion (it cannot take insertions).
"""

from __future__ import annotations

import enum
import math
from dataclasses import replace

import numpy as np

from rx200_opt.planning.base import Planner, PlanningTimeout, Problem, Solution
from rx200_opt.planning.budget import Budget
from rx200_opt.planning.checking import MotionChecker


class Status(enum.Enum):
    """Outcome of one ``extend_tree`` walk (report section II.C.2c)."""

    REACHED = "Reached"
    ADVANCED = "Advanced"
    TRAPPED = "Trapped"


class Tree:
    """A tree of joint configurations in a growing array, with vectorised nearest-neighbour search.

    Args:
        roots: The root configurations (r, 5) [rad]; several roots make a forest (the goal tree of
            RRT-Connect grows from every IK solution of a pose goal).
    """

    def __init__(self, roots: np.ndarray) -> None:
        roots = np.atleast_2d(roots)
        cap = max(256, 4 * len(roots))
        self._X = np.empty((cap, roots.shape[1]))
        self._parent = np.empty(cap, dtype=np.int64)
        self._root = np.empty(cap, dtype=np.int64)
        self.n = len(roots)
        self._X[: self.n] = roots
        self._parent[: self.n] = -1
        self._root[: self.n] = np.arange(self.n)

    @property
    def nodes(self) -> np.ndarray:
        """The configurations (n, 5) of the tree, a view."""
        return self._X[: self.n]

    def nearest(self, q: np.ndarray) -> int:
        """Index of the node closest to ``q`` (Euclidean norm in joint space)."""
        diff = self._X[: self.n] - q
        return int(np.einsum("ij,ij->i", diff, diff).argmin())

    def add_chain(self, nodes: np.ndarray, parent: int) -> int:
        """Append ``nodes`` (k, 5) as a chain hanging from ``parent``; returns the last index."""
        k = len(nodes)
        if self.n + k > len(self._X):
            cap = max(2 * len(self._X), self.n + k)
            self._X = np.concatenate([self._X, np.empty((cap - len(self._X), self._X.shape[1]))])
            self._parent = np.concatenate([self._parent, np.empty(cap - len(self._parent), dtype=np.int64)])
            self._root = np.concatenate([self._root, np.empty(cap - len(self._root), dtype=np.int64)])
        idx = np.arange(self.n, self.n + k)
        self._X[idx] = nodes
        self._parent[idx] = np.concatenate([[parent], idx[:-1]])
        self._root[idx] = self._root[parent]
        self.n += k
        return int(idx[-1])

    def branch(self, i: int) -> np.ndarray:
        """Configurations from the root down to node ``i`` (m, 5)."""
        chain = []
        while i >= 0:
            chain.append(i)
            i = int(self._parent[i])
        return self._X[chain[::-1]].copy()

    def root_of(self, i: int) -> int:
        """Index of the root that node ``i`` grows from."""
        return int(self._root[i])


def extend(
    tree: Tree, motion: MotionChecker, target: np.ndarray, step: float, reach: float = math.inf
) -> tuple[Status, int]:
    """The report's ``extend_tree`` to its end: grow ``tree`` from its nearest node toward ``target``.

    Returns:
        The status (Reached when the last new node is ``target``, Advanced when a collision stopped
        the walk after at least one step, Trapped when the first step collides) and the index of the
        last node added (the nearest node when Trapped).
    """
    near = tree.nearest(target)
    q_near = tree.nodes[near]
    d = float(np.linalg.norm(target - q_near))
    if d > reach:  # walk at most ``reach`` toward the target
        target = q_near + (reach / d) * (target - q_near)
    nodes = motion.advance(q_near, target, step)
    if len(nodes) == 0:
        return Status.TRAPPED, near
    last = tree.add_chain(nodes, near)
    reached = bool(np.array_equal(nodes[-1], target))
    return (Status.REACHED if reached else Status.ADVANCED), last


class RRT(Planner):
    """The report's RRT (section II.C.2, Algorithm 1): one tree from the start, goal-biased.

    Args:
        step: Extension step [rad] (the report's ``step_size`` = 0.1).
        goal_bias: Probability of sampling a goal instead of a random configuration (report: 10 %).
        goal_tolerance: A new node this close to a goal [rad] is *Reached* when the motion from it to
            the goal is free (the report's ``bias`` = 0.1); the path then ends exactly on the goal.
        direct: Try the straight motion from start to each goal first.
    """

    name = "rrt"

    def __init__(
        self, step: float = 0.1, goal_bias: float = 0.1, goal_tolerance: float = 0.1, direct: bool = True
    ) -> None:
        self.step = self.positive_option("step", step)
        self.goal_bias = self.fraction_option("goal_bias", goal_bias)
        self.goal_tolerance = self.positive_option("goal_tolerance", goal_tolerance)
        self.direct = bool(direct)

    def extend_toward(self, tree: Tree, motion: MotionChecker, target: np.ndarray) -> tuple[Status, int]:
        """Grow ``tree`` toward ``target``: the report's ``extend_tree`` in steps of :attr:`step`.

        A subclass may change the extension rule here: return the status and the index of the last
        node added (the nearest node when Trapped), with every motion checked through ``motion``.
        """
        return extend(tree, motion, target, self.step)

    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        """Grow the tree until a goal is reached or the budget is spent (checked before every iteration)."""
        goals = problem.goals
        if self.direct:
            for g, goal in enumerate(goals):
                if motion.edge_is_free(problem.start, goal):
                    return Solution(np.stack([problem.start, goal]), nodes=1, iterations=0, goal_index=g)
        tree = Tree(problem.start)
        iterations = 0
        while not budget.spent():
            iterations += 1
            if rng.random() < self.goal_bias:
                target = goals[rng.integers(len(goals))]
            else:
                target = rng.uniform(problem.lower, problem.upper)
            n_before = tree.n
            status, _ = self.extend_toward(tree, motion, target)
            if status is Status.TRAPPED:
                continue
            # Reached: a new node within goal_tolerance of a goal, and the motion onto the goal free.
            new = tree.nodes[n_before:]
            diff = new[:, None, :] - goals[None, :, :]
            dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
            for flat in np.argsort(dist, axis=None):
                i, g = np.unravel_index(flat, dist.shape)
                if dist[i, g] > self.goal_tolerance:
                    break
                node = n_before + int(i)
                if dist[i, g] == 0.0 or motion.edge_is_free(tree.nodes[node], goals[g]):
                    branch = tree.branch(node)
                    if dist[i, g] > 0.0:
                        branch = np.concatenate([branch, goals[g][None]])
                    return Solution(branch, nodes=tree.n, iterations=iterations, goal_index=int(g))
        raise PlanningTimeout(nodes=tree.n, iterations=iterations)


class RRTConnect(Planner):
    """Bidirectional RRT-Connect (Kuffner and LaValle 2000) with the report's ``extend_tree`` steps.

    One tree grows from the start, the other from every goal configuration at once. Each iteration
    EXTENDs one tree toward a uniform sample (at most ``reach`` rad, until reached or trapped), then
    CONNECTs the other tree to the newest node (unlimited walk until reached or trapped); the trees
    swap roles after every iteration. When the CONNECT walk reaches the node, the two branches join
    into the path. Both walks lay nodes every ``step`` and check their motions densely.

    Args:
        step: Node spacing of the walks [rad] (the report's 0.1).
        direct: Try the straight motion from start to each goal first.
        nearest_goal_first: First plan to the goal nearest to the start alone (see :meth:`solve`).
        nearest_goal_share: Share of the budget (checks and seconds) that first attempt may use.
        reach: Longest EXTEND walk toward a sample [rad] (``math.inf``: until trapped, like the
            CONNECT walk). A bounded walk spends fewer collision checks on branches that lead
            nowhere (checks per problem: ``benchmarks/results/planners.md``).
    """

    name = "rrt_connect"

    def __init__(
        self,
        step: float = 0.1,
        direct: bool = True,
        reach: float = 1.0,
        nearest_goal_first: bool = True,
        nearest_goal_share: float = 0.3,
    ) -> None:
        self.step = self.positive_option("step", step)
        self.direct = bool(direct)
        self.reach = math.inf if reach == math.inf else self.positive_option("reach", reach)
        self.nearest_goal_first = bool(nearest_goal_first)
        self.nearest_goal_share = self.fraction_option("nearest_goal_share", nearest_goal_share)

    def extend_toward(self, tree: Tree, motion: MotionChecker, target: np.ndarray) -> tuple[Status, int]:
        """EXTEND: grow ``tree`` toward a sample, at most :attr:`reach` rad, in steps of :attr:`step`.

        A subclass may change the rule (return the status and the last node's index, the nearest
        node when Trapped; check every motion through ``motion``).
        """
        return extend(tree, motion, target, self.step, self.reach)

    def connect(self, tree: Tree, motion: MotionChecker, target: np.ndarray) -> tuple[Status, int]:
        """CONNECT: grow ``tree`` toward the other tree's newest node until reached or trapped.

        The trees join when this returns Reached (its last node is then ``target``). A subclass
        may change the rule, as :meth:`extend_toward`.
        """
        return extend(tree, motion, target, self.step)

    def solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        """Grow both trees until they connect or the budget is spent (checked before every iteration).

        With several goals and ``nearest_goal_first``, a goal tree rooted at the goal nearest to
        the start gets the first ``nearest_goal_share`` of the budget (checks and seconds left): the
        wrist-turned alternatives of a grasp are usually longer detours. Then the trees grow again
        from every goal.
        """
        nodes = iterations = 0
        if self.nearest_goal_first and len(problem.goals) > 1:
            g = int(np.argmin(np.linalg.norm(problem.goals - problem.start, axis=1)))
            try:
                sol = self._solve(
                    replace(problem, goals=problem.goals[g : g + 1]),
                    motion,
                    rng,
                    budget.share(self.nearest_goal_share),
                )
                return replace(sol, goal_index=g)
            except PlanningTimeout as exc:
                nodes, iterations = exc.nodes, exc.iterations
        try:
            sol = self._solve(problem, motion, rng, budget)
        except PlanningTimeout as exc:
            raise PlanningTimeout(nodes + exc.nodes, iterations + exc.iterations) from None
        return replace(sol, nodes=sol.nodes + nodes, iterations=sol.iterations + iterations)

    def _solve(self, problem: Problem, motion: MotionChecker, rng: np.random.Generator, budget: Budget) -> Solution:
        goals = problem.goals
        if self.direct:
            for g, goal in enumerate(goals):
                if motion.edge_is_free(problem.start, goal):
                    return Solution(np.stack([problem.start, goal]), nodes=1 + len(goals), iterations=0, goal_index=g)
        start_tree, goal_tree = Tree(problem.start), Tree(goals)
        a, b = start_tree, goal_tree
        iterations = 0
        while not budget.spent():
            iterations += 1
            target = rng.uniform(problem.lower, problem.upper)
            status, new = self.extend_toward(a, motion, target)
            if status is not Status.TRAPPED:
                q_new = a.nodes[new].copy()
                status_b, other = self.connect(b, motion, q_new)
                if status_b is Status.REACHED:
                    i_start, i_goal = (new, other) if a is start_tree else (other, new)
                    head = start_tree.branch(i_start)
                    tail = goal_tree.branch(i_goal)[::-1]
                    # head ends and tail starts at the same configuration: keep it once.
                    waypoints = np.concatenate([head, tail[1:]])
                    return Solution(
                        waypoints,
                        nodes=start_tree.n + goal_tree.n,
                        iterations=iterations,
                        goal_index=goal_tree.root_of(i_goal),
                    )
            a, b = b, a
        raise PlanningTimeout(nodes=start_tree.n + goal_tree.n, iterations=iterations)
