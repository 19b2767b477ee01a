"""The demo mission ``skyplume serve`` starts with (thesis Table 4.1, both objectives)."""

from __future__ import annotations

import logging
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from agents.protocol.scenario import parse_scenario
from backend.crud.missions import create_mission
from backend.models import Mission

logger = logging.getLogger(__name__)

DEMO_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "table41_both.json"


def ensure_demo_mission(db: Session, path: Path = DEMO_SCENARIO) -> Mission:
    """The mission named as the demo scenario; created as a draft if none exists.

    Raises:
        FileNotFoundError: the scenario file is missing.
        agents.protocol.scenario.ScenarioError: it does not validate.
    """
    scenario = parse_scenario(path.read_text())
    existing = db.scalars(
        select(Mission).where(Mission.name == scenario.name).order_by(Mission.id)
    ).first()
    if existing is not None:
        return existing
    mission = create_mission(db, scenario, actor="demo")
    logger.info("created demo mission %s (%s)", mission.id, mission.name)
    return mission
