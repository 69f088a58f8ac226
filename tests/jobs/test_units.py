from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.jobs import Unit, content_key
from afford_sim.jobs.units import KEY_LENGTH


def test_content_key_ignores_dict_order() -> None:
    a = content_key({"scan": "abc", "params": {"voxel_m": 0.01, "k": 5}, "version": "1"})
    b = content_key({"version": "1", "params": {"k": 5, "voxel_m": 0.01}, "scan": "abc"})
    assert a == b
    assert len(a) == KEY_LENGTH and int(a, 16) >= 0


def test_content_key_changes_with_any_parameter() -> None:
    base = {"scan": "abc", "params": {"voxel_m": 0.01, "k": 5}}
    changed = {"scan": "abc", "params": {"voxel_m": 0.02, "k": 5}}
    assert content_key(base) != content_key(changed)
    assert content_key(base) != content_key({**base, "extra": None})


def test_content_key_is_stable_across_releases() -> None:
    # sha256 of '{"a":"x","b":[1,2.5]}': a change here silently redoes every stored unit
    assert content_key({"b": [1, 2.5], "a": "x"}) == "66efddae6a97500318e4c6cdc4bc0414"
    assert content_key({"a": "x", "b": (1, 2.5)}) == "66efddae6a97500318e4c6cdc4bc0414"


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"x": np.int64(1)}, "int64"),
        ({"x": np.arange(2)}, "ndarray"),
        ({"x": math.nan}, "NaN"),
        ({"x": {1, 2}}, "set"),
    ],
)
def test_content_key_refuses_non_json(bad: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match="must be JSON-able") as info:
        content_key(bad)
    assert match in str(info.value)


def test_unit_refuses_a_key_that_is_not_a_content_key() -> None:
    with pytest.raises(ConfigError, match="32 lowercase hex digits"):
        Unit("../escape", "bad unit", {})
