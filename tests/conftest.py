"""Fixtures shared by the tests (helper functions are in ``helpers.py``)."""

from __future__ import annotations

import pytest
from helpers import CASES


@pytest.fixture
def sod_raw() -> dict:
    """The Sod shock tube as a raw table."""
    import tomllib

    return tomllib.loads((CASES / "sod-shock-tube" / "case.toml").read_text())


@pytest.fixture(autouse=True, scope="session")
def _checkpoint_key_dir(tmp_path_factory) -> None:
    """Sign the suite's checkpoints with a key of its own, not the user's
    (``spraysolver.signing``; subprocesses inherit the variable)."""
    import os

    from spraysolver.signing import CONFIG_ENV

    os.environ.setdefault(CONFIG_ENV, str(tmp_path_factory.mktemp("config")))
