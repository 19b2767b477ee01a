"""/api/health: liveness and database reachability (no token needed)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel
from sqlalchemy import text

from backend.api.deps import SessionDep, SettingsDep

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: Literal["ok"]
    database: str


@router.get("/health", response_model=Health)
def health(db: SessionDep, settings: SettingsDep) -> Health:
    db.execute(text("SELECT 1"))
    return Health(status="ok", database=settings.backend_name)
