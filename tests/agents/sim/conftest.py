from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest


@pytest.fixture
def design_doc() -> dict[str, Any]:
    """The DESIGN.md 2.2 example scenario (a copy per test)."""
    path = Path(__file__).resolve().parents[1] / "protocol" / "design_example.json"
    return json.loads(path.read_text())
