"""Fixtures of the argo_synth tests."""

from __future__ import annotations

import pytest
from synth_helpers import toy_scenario

from argo_synth.core.scene import Scenario


@pytest.fixture
def toy() -> Scenario:
    return toy_scenario()
