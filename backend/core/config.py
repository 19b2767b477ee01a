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
        zenoh_mode: the backend's Zenoh session: ``router`` (default: it is the
            local router agents connect to), or ``peer`` / ``client`` of an
            external router named in ``zenoh_connect``.
        zenoh_listen: endpoints the session listens on (comma separated in the
            environment); loopback by default, never every interface.
        zenoh_connect: endpoints to connect to (an external router or peers).
        zenoh_agent_endpoint: the endpoint launched agents connect to; default
            the first listen endpoint (router) or the first connect endpoint.
        agent_log_dir: where launched agent and world processes write their
            output (``<dir>/mission-<id>/<process>.log``).
        stop_agents_on_exit: stop launched agents when the service shuts down
            (default: they fly on, decentralized, and a restarted service
            resumes their missions).
        ingest_batch_max: most rows the bridge writes in one transaction.
        ingest_flush_s: longest a received message waits before it is written [s].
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
    zenoh_mode: Literal["router", "peer", "client"] = "router"
    zenoh_listen: Annotated[list[str], NoDecode] = ["tcp/127.0.0.1:7447"]
    zenoh_connect: Annotated[list[str], NoDecode] = []
    zenoh_agent_endpoint: str | None = None
    agent_log_dir: Path = Path("./data/agents")
    stop_agents_on_exit: bool = False
    ingest_batch_max: Annotated[int, Field(ge=1, le=100_000)] = 5000
    ingest_flush_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.05

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [o.strip().rstrip("/") for o in value.split(",") if o.strip()]
        return value

    @field_validator("zenoh_listen", "zenoh_connect", mode="before")
    @classmethod
    def _split_endpoints(cls, value: object) -> object:
        if isinstance(value, str):
            return [e.strip() for e in value.split(",") if e.strip()]
        return value

    @model_validator(mode="after")
    def _valid_zenoh(self) -> Settings:
        from agents.transport.zenoh_session import SessionConfig

        try:
            SessionConfig(mode=self.zenoh_mode, listen=tuple(self.zenoh_listen),
                          connect=tuple(self.zenoh_connect))
            if self.zenoh_agent_endpoint is not None:
                SessionConfig(mode="peer", connect=(self.zenoh_agent_endpoint,))
        except ValueError as exc:
            raise ValueError(f"SKYPLUME_ZENOH_*: {exc}") from None
        if self.zenoh_mode == "router" and not self.zenoh_listen:
            raise ValueError("SKYPLUME_ZENOH_LISTEN: a router needs a listen endpoint")
        return self

    def agent_endpoint(self) -> str:
        """The Zenoh endpoint launched agents connect to."""
        if self.zenoh_agent_endpoint is not None:
            return self.zenoh_agent_endpoint
        if self.zenoh_mode == "router" or not self.zenoh_connect:
            return self.zenoh_listen[0]
        return self.zenoh_connect[0]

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
