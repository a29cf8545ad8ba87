"""Shared fixtures: the thesis files and small configurations written in the tests."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "examples" / "thesis"


@pytest.fixture
def thesis_file():
    """Path of a thesis experiment file by stem (xor, dpv, dpnv, navigation)."""
    return lambda stem: THESIS / f"{stem}.xml"
