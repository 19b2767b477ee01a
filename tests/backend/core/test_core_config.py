"""Settings: DATABASE_URL, CORS list, placeholder secrets refused outside development."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from backend.core.config import DEFAULT_DATABASE_URL, Settings


def test_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DATABASE_URL", raising=False)
    s = Settings(_env_file=None)  # type: ignore[call-arg]
    assert s.database_url == DEFAULT_DATABASE_URL == "sqlite:///./data/skyplume.db"
    assert s.backend_name == "sqlite"
    assert str(s.sqlite_path()) == "data/skyplume.db"
    assert s.environment == "development" and s.read_requires_token is True


def test_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DATABASE_URL", "postgresql://postgres@127.0.0.1:5432/x")
    monkeypatch.setenv("SKYPLUME_CORS_ORIGINS", "http://a.example, http://b.example/")
    monkeypatch.setenv("SKYPLUME_READ_REQUIRES_TOKEN", "false")
    s = Settings(_env_file=None)  # type: ignore[call-arg]
    assert s.backend_name == "postgresql" and s.sqlite_path() is None
    assert s.cors_origins == ["http://a.example", "http://b.example"]
    assert s.read_requires_token is False


def test_bad_urls_are_rejected() -> None:
    with pytest.raises(ValidationError, match="DATABASE_URL"):
        Settings(database_url="not a url")
    with pytest.raises(ValidationError, match="only sqlite and postgresql"):
        Settings(database_url="mysql://root@localhost/x")


def test_placeholder_secrets_only_in_development(caplog: pytest.LogCaptureFixture) -> None:
    url = "postgresql://postgres:changethis@127.0.0.1/x"
    Settings(database_url=url, environment="development")
    assert "placeholder" in caplog.text
    with pytest.raises(ValidationError, match="placeholder"):
        Settings(database_url=url, environment="production")
    with pytest.raises(ValidationError, match="placeholder"):
        Settings(bootstrap_token="changethis", environment="production")
    with pytest.raises(ValidationError, match="at least 16"):
        Settings(bootstrap_token="short-token", environment="production")
    Settings(bootstrap_token="a-real-secret-of-some-length", environment="production")
