from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dualgraph import generate_scenario

DATA = Path(__file__).parent / "data"


def load_cases(name: str) -> list[dict]:
    """Golden cases copied from the shared fixtures (``tests/data`` keeps a clone self-contained)."""
    return json.loads((DATA / name).read_text())["cases"]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def scenario56():
    """A default-sized scenario: N = 5, M = 6, C = 0.5."""
    return generate_scenario(np.random.default_rng(7), 5, 6, 0.5)
