"""Service settings: one pydantic-settings class read from the environment and ``.env``.

Every variable is ``SKYPLUME_<FIELD>`` except the database URL, which is the
conventional ``DATABASE_URL`` (``SKYPLUME_DATABASE_URL`` is accepted too).
The CLI (``skyplume token``, ``skyplume serve``) and the server read the same
class, so one ``DATABASE_URL`` selects the database for both.
"""

from __future__ import annotations

import logging
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError

logger = logging.getLogger(__name__)

DEFAULT_DATABASE_URL = "sqlite:///./data/skyplume.db"
#: Values that mean "nobody set this": rejected outside development.
PLACEHOLDER_SECRETS = frozenset({"changethis", "changeme", "secret", "password", "token"})


class Settings(BaseSettings):
    """Configuration of the mission service.

    Attributes:
        database_url: SQLAlchemy URL. SQLite (default, a file under ``./data/``,
            opened in WAL mode) or PostgreSQL (``postgresql://user@host/db``;
            the psycopg 3 driver is used).
        environment: ``development`` tolerates placeholder secrets with a
            warning; ``production`` refuses to start with them.
        cors_origins: browser origins allowed to call the API (comma separated
            in the environment); empty disables CORS headers.
        read_requires_token: reads need a viewer (or operator) token; set false
            to open read-only access to anyone who can reach the port.
        bootstrap_token: optional operator token taken from the environment
            (for deployments that cannot run ``skyplume token create`` first).
        migrate_on_start: apply Alembic migrations when the app starts.
        page_limit_max: largest ``limit`` a data query accepts.
    """

    model_config = SettingsConfigDict(
        env_prefix="SKYPLUME_", env_file=".env", extra="ignore", frozen=True
    )

    database_url: str = Field(
        default=DEFAULT_DATABASE_URL,
        validation_alias=AliasChoices("DATABASE_URL", "SKYPLUME_DATABASE_URL", "database_url"),
    )
    environment: Literal["development", "production"] = "development"
    cors_origins: Annotated[list[str], NoDecode] = []
    read_requires_token: bool = True
    bootstrap_token: str | None = None
    migrate_on_start: bool = True
    page_limit_max: Annotated[int, Field(ge=1, le=100_000)] = 5000

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [o.strip().rstrip("/") for o in value.split(",") if o.strip()]
        return value

    @field_validator("database_url")
    @classmethod
    def _valid_url(cls, value: str) -> str:
        try:
            url = make_url(value)
        except ArgumentError as exc:
            raise ValueError(f"DATABASE_URL is not a database URL: {exc}") from None
        if url.get_backend_name() not in ("sqlite", "postgresql"):
            raise ValueError("DATABASE_URL: only sqlite and postgresql are supported")
        return value

    @model_validator(mode="after")
    def _no_placeholder_secrets(self) -> Settings:
        secrets = {
            "SKYPLUME_BOOTSTRAP_TOKEN": self.bootstrap_token,
            "DATABASE_URL password": make_url(self.database_url).password,
        }
        for name, value in secrets.items():
            if value is None or str(value).lower() not in PLACEHOLDER_SECRETS:
                continue
            message = f"{name} is the placeholder {str(value)!r}; set a real secret"
            if self.environment != "development":
                raise ValueError(message)
            logger.warning("%s (tolerated in development)", message)
        if self.bootstrap_token is not None and len(self.bootstrap_token) < 16:
            if self.environment != "development":
                raise ValueError("SKYPLUME_BOOTSTRAP_TOKEN must be at least 16 characters")
            logger.warning("SKYPLUME_BOOTSTRAP_TOKEN is short (tolerated in development)")
        return self

    @property
    def backend_name(self) -> str:
        """``sqlite`` or ``postgresql``."""
        return make_url(self.database_url).get_backend_name()

    def sqlite_path(self) -> Path | None:
        """The SQLite database file, or ``None`` for in-memory / PostgreSQL."""
        url = make_url(self.database_url)
        if url.get_backend_name() != "sqlite" or url.database in (None, "", ":memory:"):
            return None
        return Path(url.database)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process-wide settings, read once from the environment."""
    return Settings()
