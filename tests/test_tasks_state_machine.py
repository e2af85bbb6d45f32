"""The report's state machine (rx200_opt.tasks.state_machine): its geometric tests and a run's bookkeeping."""

import math

import numpy as np
import pytest

from rx200_opt.collision import CollisionChecker
from rx200_opt.errors import RX200Error
from rx200_opt.scene import LARGE_BLOCK, SMALL_BLOCK, Block, Scene
from rx200_opt.sim import KinematicWorld
from rx200_opt.sim.detector import Detection
from rx200_opt.sim.judge import Judge
from rx200_opt.tasks.missions import make_belief, start_run
from rx200_opt.tasks.state_machine import (
    MAX_ATTEMPTS,
    STACK_TOLERANCE,
    in_shadow,
    is_free,
    resting_on,
    stack_height,
    top_of_column,
)

L, S = LARGE_BLOCK, SMALL_BLOCK


def det(name, x, y, z_bottom, size=L):
    """A detection of an upright block whose bottom is at ``z_bottom`` [m]."""
    return Detection(name, "red", size, np.array([x, y, z_bottom + size / 2]), 0.0)


def tower(x, y, sizes, names="abcdefgh", dx=0.0):
    """Detections of a tower at (x, y): one block on another, each shifted ``dx`` [m] from the one below."""
    out, z = {}, 0.0
    for k, s in enumerate(sizes):
        out[names[k]] = det(names[k], x + k * dx, y, z, s)
        z += s
    return out


def test_is_free_is_false_within_5_cm_of_a_block_unless_it_is_ignored():
    """A spot is free when every detected block is more than 0.05 m away; ignored blocks do not count."""
    dets = {"a": det("a", 0.10, 0.20, 0.0)}
    assert not is_free(np.array([0.10, 0.24]), dets) and is_free(np.array([0.10, 0.26]), dets)
    assert is_free(np.array([0.10, 0.20]), dets, ignore=("a",)) and is_free(np.array([0.0, 0.0]), {})


def test_a_tower_shadows_the_blocks_beyond_it_on_its_heading_only():
    """A block beyond a tower is shadowed when its plane through the waist passes the tower within the clearance."""
    t = np.array([0.0, 0.25])
    assert in_shadow(np.array([0.0, 0.33]), t) and in_shadow(np.array([0.03, 0.30]), t)
    assert not in_shadow(np.array([0.0, 0.15]), t)  # nearer the waist than the tower
    assert not in_shadow(np.array([0.20, 0.25]), t)  # its plane passes 0.16 m from the tower
    assert in_shadow(np.array([0.20, 0.25]), t, clearance=0.2)  # unless the corridor is that wide
    assert not in_shadow(np.array([0.0, -0.30]), t)  # behind the waist


@pytest.mark.parametrize("heading", np.linspace(-math.pi, math.pi, 9))
def test_the_shadow_turns_with_the_tower(heading):
    """The shadow test depends on the positions relative to the waist axis only: rotating both keeps it."""
    R = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    t, beyond, aside = np.array([0.0, 0.25]), np.array([0.02, 0.32]), np.array([0.12, 0.25])
    assert in_shadow(R @ beyond, R @ t) and not in_shadow(R @ aside, R @ t)


def test_resting_on_finds_the_blocks_on_a_top_and_not_beside_or_above_it():
    """Only blocks whose bottom is at the block's top, centred within STACK_TOLERANCE, rest on it."""
    dets = tower(0.1, 0.2, (L, S, S))
    dets["beside"] = det("beside", 0.1 + STACK_TOLERANCE + 0.001, 0.2, L, S)
    dets["floating"] = det("floating", 0.1, 0.2, L + 0.01, S)
    assert [d.name for d in resting_on(dets, dets["a"])] == ["b"]
    assert [d.name for d in resting_on(dets, dets["b"])] == ["c"]
    assert resting_on(dets, dets["c"]) == []


def test_the_top_of_a_column_is_its_highest_block_or_none():
    """top_of_column follows the column up to its last block; a block with nothing on it has none."""
    dets = tower(0.0, 0.25, (L, L, S))
    assert top_of_column(dets, dets["a"]).name == "c" and top_of_column(dets, dets["b"]).name == "c"
    assert top_of_column(dets, dets["c"]) is None


def test_stack_height_counts_each_level_centred_on_the_one_below():
    """A straight tower counts every block; one that drifts past STACK_TOLERANCE per level stops there."""
    assert stack_height(tower(0.0, 0.25, (L, L, S, S)), (0.0, 0.25)) == 4
    assert stack_height(tower(0.0, 0.25, (L, L, L), dx=STACK_TOLERANCE + 0.002), (0.0, 0.25)) == 1
    assert stack_height(tower(0.0, 0.25, (L, L)), (0.2, 0.25)) == 0


def test_stack_height_does_not_count_a_gap():
    """A block that hangs above the one below (a gap of 5 mm) ends the stack there."""
    dets = tower(0.0, 0.25, (L,))
    dets["up"] = det("up", 0.0, 0.25, L + 0.005)
    assert stack_height(dets, (0.0, 0.25)) == 1


@pytest.fixture
def run(robot):
    """A task-1 run in the kinematic world on two blocks, with the oracle's detector."""
    scene = Scene([Block("b", (0.0, 0.25, L / 2)), Block("c", (0.15, 0.20, L / 2))])
    world = KinematicWorld(CollisionChecker(robot, scene))
    belief = make_belief("oracle", world, Judge(world), robot, 0, (0.0, 0.0))
    return start_run(1, world, belief, 0, None, False, None)


def test_a_failure_is_recorded_with_its_step_and_counted_until_the_block_is_given_up(run):
    """fail() keeps the message's step and the time; after MAX_ATTEMPTS failures the block is given up."""
    for k in range(MAX_ATTEMPTS):
        assert not run.give_up("b")
        run.fail("b", RX200Error(f"pick b: try {k}"))
    assert run.give_up("b") and not run.give_up("c")
    assert [f.step for f in run.failures] == ["pick b"] * MAX_ATTEMPTS
    assert all(f.block == "b" and f.time == run.elapsed for f in run.failures)
    run.fail(None, RX200Error("no colon here"))
    assert run.failures[-1].step == "task" and run.attempts == {"b": MAX_ATTEMPTS}


def test_a_move_puts_the_block_where_asked_and_a_task_sees_it_there(run):
    """move() picks a block and places it: handled counts it, its target and the world's block agree."""
    dets = run.detect()
    assert set(dets) == {"b", "c"}
    assert run.move(dets["b"], np.array([-0.15, 0.20]), 0.0)
    assert run.handled == 1 and not run.world.holding and run.failures == []
    np.testing.assert_allclose(run.targets["b"], (-0.15, 0.20, L / 2), atol=1e-9)
    np.testing.assert_allclose(run.world.scene.block("b").position[:2], (-0.15, 0.20), atol=2e-3)
    np.testing.assert_allclose(run.detect()["b"].position[:2], (-0.15, 0.20), atol=2e-3)


def test_a_move_to_an_unreachable_place_fails_and_lets_go_of_the_block(run):
    """A place out of reach is a recorded failure of that block; the gripper ends empty and the arm free."""
    dets = run.detect()
    assert not run.move(dets["c"], np.array([0.60, 0.40]), 0.0)
    assert run.attempts == {"c": 1} and run.failures[0].block == "c" and not run.world.holding
    assert run.mover.checker.is_free(run.world.q)


def test_the_budget_is_motion_plus_planning_time(run):
    """out_of_time() compares motion + planning time with the budget (BUDGETS[1] here)."""
    assert run.elapsed == 0.0 and not run.out_of_time() and run.budget == 240.0
    run.budget = 0.0
    assert run.out_of_time()


def test_a_boxed_in_block_is_picked_once_neighbours_its_grasps_ran_into_are_moved_away(robot):
    """No grasp of a block with a neighbour on every side: each failure names them and moves one to a slot.

    The fingers close along one axis: once the two neighbours across one of them are gone, the block moves.
    """
    around = [("e", 0.05, 0.0), ("w", -0.05, 0.0), ("n", 0.0, 0.05), ("s", 0.0, -0.05)]
    scene = Scene([Block("b", (0.0, 0.25, L / 2))] + [Block(n, (dx, 0.25 + dy, L / 2)) for n, dx, dy in around])
    world = KinematicWorld(CollisionChecker(robot, scene))
    run = start_run(2, world, make_belief("oracle", world, Judge(world), robot, 0, (0.0, 0.0)), 0, None, False, None)
    assert not run.move(run.detect()["b"], np.array([-0.15, 0.20]), 0.0)
    assert "no grasp" in run.failures[0].reason and all(n in run.failures[0].reason for n, _, _ in around)
    assert run.handled == 1 and sum(world.scene.block(n).position[1] < 0 for n, _, _ in around) == 1  # to a slot
    moved = any(run.move(run.detect()["b"], np.array([-0.15, 0.20]), 0.0) for _ in range(MAX_ATTEMPTS - 1))
    assert moved and not run.give_up("b")
    np.testing.assert_allclose(world.scene.block("b").position[:2], (-0.15, 0.20), atol=2e-3)
    gone = {n for n, _, _ in around if world.scene.block(n).position[1] < 0}
    assert gone in ({"e", "w"}, {"n", "s"})
