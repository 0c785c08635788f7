"""Shared fixtures: the tiny scenario of ``tests/helpers.py`` as a file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import TINY


@pytest.fixture(scope="session")
def tiny_yaml(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenarios") / "tiny.yaml"
    path.write_text(TINY)
    return path
