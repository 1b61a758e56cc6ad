import copy
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture
def case1_raw():
    """The parsed case-1 TOML (a fresh deep copy per test)."""
    return copy.deepcopy(tomllib.loads((CONFIGS / "finger_case1.toml").read_text()))


def load_raw(raw, name="finger_case1.toml"):
    from fatimp_nd import config

    return config.from_dict(raw, source=CONFIGS / name)
