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


@pytest.fixture(autouse=True)
def fresh_declaration_under_mutation():
    """Under mutmut (MUTANT_UNDER_TEST set), every cache of htc_plan is emptied before each test:
    the declaration, the stage functions and the back-ends are otherwise built once, before mutmut
    forks each mutant's run, so a mutant of the code that builds them would never run (and the
    stats would credit only the first test that built them). Mutation runs set HTC_PLAN_NO_COMPILE
    too, so a mutated declaration is not compiled. Nothing is done outside mutmut."""
    if os.environ.get("MUTANT_UNDER_TEST"):
        import sys

        for name, module in list(sys.modules.items()):
            if name.startswith("htc_plan.") and module is not None:
                for value in list(vars(module).values()):
                    if callable(getattr(value, "cache_clear", None)):
                        value.cache_clear()
    yield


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
