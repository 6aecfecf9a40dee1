import os
from pathlib import Path

import pytest

from htc_plan.model.machine import default_machine
from htc_plan.model.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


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
