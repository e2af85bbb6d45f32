"""Fuzzing every public entry point (tests/fuzzing.py): hostile inputs get an RX200Error and change nothing.

Each test draws cases with hypothesis (one or two arguments hostile, the others valid) and asserts
the outcome of every call: accepted, or rejected with an :class:`~rx200_opt.errors.RX200Error` whose
message names the argument or its value, and in both cases the shared robot, checker, scene and
trajectory answer the probe calls exactly as before. ``benchmarks/fuzz.py`` runs the same cases
10,000 times per entry point.
"""

import warnings

import pytest
from fuzzing import World, entry_points, run_case
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

_WORLD = World.build()


@pytest.fixture(scope="module")
def world():
    yield _WORLD
    _WORLD.files.close()


#: Examples per entry point: the suite's whole fuzz run stays within about half a minute.
EXAMPLES = {"run_task": 25, "CLI arguments": 25, "plan": 40, "time_path": 40}

NAMES = [ep.name for ep in entry_points(_WORLD)]


@pytest.mark.parametrize("name", NAMES)
def test_hostile_inputs_are_rejected_by_name_and_change_nothing(world, name):
    """No exception but an RX200Error naming the argument, and no change the probes see, for any case."""
    ep = next(e for e in entry_points(world) if e.name == name)
    before = world.probe()

    @settings(max_examples=EXAMPLES.get(name, 60), deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(st.data())
    def case(data):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            outcome = run_case(ep, world, lambda options: data.draw(st.sampled_from(options)), before)
        assert outcome.kind in ("ok", "rejected"), f"{outcome.kind}: {outcome.detail}"

    case()
