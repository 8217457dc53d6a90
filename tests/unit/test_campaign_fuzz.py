"""Property-based hardening of campaign files: any mutation of a valid campaign either
loads or is refused with one printable ``ConfigError`` line naming the file."""

from __future__ import annotations

import os
import tomllib

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_campaign import CAMPAIGN
from test_config import mutated, mutation

from spraysolver.campaign.schema import load_campaign
from spraysolver.case.errors import ConfigError

BASE = tomllib.loads(CAMPAIGN)


@settings(
    max_examples=int(os.environ.get("SPRAYSOLVER_FUZZ_EXAMPLES", "100")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(mutations=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_campaigns_load_or_raise_one_line(tmp_path, mutations):
    raw = mutated(BASE, mutations)
    path = tmp_path / "campaign.toml"
    try:
        path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    except (TypeError, ValueError):  # not representable in TOML (e.g. None): nothing to load
        return
    before = sorted(p.name for p in tmp_path.iterdir())
    try:
        load_campaign(path)
    except ConfigError as err:
        text = str(err)
        assert text.startswith(str(path)), text
        assert len(text.splitlines()) == 1 and text.isprintable(), text
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
