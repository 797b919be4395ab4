import pytest

from planner import systems
from planner.planning import plan_task

SYSTEM = systems.get("cart_pendulum")


@pytest.fixture(scope="session")
def swing_up_plan(tmp_path_factory):
    """The default swing-up, solved once, saved as plan.json."""
    outcome = plan_task(SYSTEM, SYSTEM.load_config("swing_up"))
    assert outcome.result.status.value == "success"
    return outcome.plan.save(tmp_path_factory.mktemp("plan") / "plan.json")
