"""Fixtures shared by the tests (helper functions are in ``helpers.py``)."""

from __future__ import annotations

import pytest
from helpers import CASES


@pytest.fixture
def sod_raw() -> dict:
    """The Sod shock tube as a raw table."""
    import tomllib

    return tomllib.loads((CASES / "sod-shock-tube" / "case.toml").read_text())
