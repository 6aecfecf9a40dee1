import os
from pathlib import Path

import pytest
from hypothesis import settings

from htc_plan.model.machine import default_machine
from htc_plan.model.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

# In CI the property tests draw the same examples every run (a failure there is reproducible);
# run locally, they search afresh each time.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session", autouse=True)
def compiled_code_cache(tmp_path_factory):
    """The tests' own cache of compiled stage functions (built once a session), not the user's."""
    if "HTC_PLAN_CACHE" not in os.environ:
        os.environ["HTC_PLAN_CACHE"] = str(tmp_path_factory.mktemp("compiled"))


@pytest.fixture(scope="session")
def htc07():
    return default_machine()


@pytest.fixture(scope="session")
def verification_problem():
    return load_problem(PROBLEMS / "paper-verification.toml")


@pytest.fixture(scope="session")
def short_problem():
    """A 6 s multi-axis demand inside HTC-07's limits."""
    import numpy as np

    from htc_plan.model.demand import Demand
    from htc_plan.model.problem import Problem

    t = np.array([0.0, 1.0, 2.0, 4.0, 6.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [0.5, 0.2, 2.5], [0.5, 0.2, 2.5], [0.0, 0.0, 1.6]])
    return Problem("short", default_machine(), Demand(t, g))
