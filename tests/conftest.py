from pathlib import Path

import pytest

from htc_plan.machine import default_machine
from htc_plan.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


@pytest.fixture(scope="session")
def htc07():
    return default_machine()


@pytest.fixture(scope="session")
def verification_problem():
    return load_problem(PROBLEMS / "paper-verification.toml")
