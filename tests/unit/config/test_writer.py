"""The TOML writer: whatever it writes, tomllib reads back as it was."""

from __future__ import annotations

import math
import tomllib

from hypothesis import given
from hypothesis import strategies as st

from fleet.config.scenario import dumps

_keys = st.text(st.characters(exclude_categories=["Cs"]), max_size=8)
_scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(st.characters(exclude_categories=["Cs"]), max_size=12)
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(_keys, inner, max_size=3),
    max_leaves=12,
)


@given(
    st.dictionaries(
        _keys,
        _values | st.lists(st.dictionaries(_keys, _values, max_size=3), max_size=3),
        max_size=5,
    )
)
def test_dumps_round_trips_through_tomllib(raw: dict[str, object]) -> None:
    assert tomllib.loads(dumps(raw)) == raw


def test_dumps_writes_floats_exactly() -> None:
    raw = {"run": {"x": 0.1 + 0.2, "tiny": 5e-324, "big": 1e300, "inf": math.inf}}
    assert tomllib.loads(dumps(raw)) == raw
