"""``skyplume token``: create prints the token last, list, revoke; DATABASE_URL picks the DB."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import select

from backend.core.security import hash_token
from backend.db.engine import create_db_engine, make_session_factory
from backend.models import ApiToken
from skyplume.cli import main


@pytest.fixture
def database_url(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    url = f"sqlite:///{tmp_path / 'tokens.db'}"
    monkeypatch.setenv("DATABASE_URL", url)
    return url


def test_create_list_revoke(database_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["token", "create", "--role", "operator", "--name", "ops"]) == 0
    out = capsys.readouterr().out
    secret = out.split()[-1]
    assert secret.startswith("skp_") and out.rstrip().endswith(secret)

    engine = create_db_engine(database_url)
    try:
        with make_session_factory(engine)() as db:
            row = db.scalars(select(ApiToken)).one()
            assert (row.name, row.role) == ("ops", "operator")
            assert row.token_hash == hash_token(secret) and secret not in row.token_hash
    finally:
        engine.dispose()

    assert main(["token", "create", "--role", "viewer"]) == 0
    viewer_out = capsys.readouterr().out
    assert "viewer token #2" in viewer_out and viewer_out.split()[-1] != secret
    assert main(["token", "revoke", "2"]) == 0
    capsys.readouterr()
    assert main(["token", "list"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert "operator" in listing[0] and "revoked" not in listing[0]
    assert "viewer" in listing[1] and "revoked" in listing[1]
    assert all("skp_" not in line for line in listing)


def test_errors_are_one_line(database_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["token", "revoke", "99"]) == 2
    assert "token 99 not found" in capsys.readouterr().err
    assert main(["token", "--database-url", "mysql://x@y/z", "list"]) == 2
    assert "only sqlite and postgresql" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["token", "create", "--role", "admin"])


def test_database_url_option_wins(
    database_url: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = f"sqlite:///{tmp_path / 'other.db'}"
    assert main(["token", "--database-url", other, "create", "--role", "viewer"]) == 0
    capsys.readouterr()
    assert main(["token", "list"]) == 0
    assert capsys.readouterr().out == ""  # DATABASE_URL's database has none
    assert (tmp_path / "other.db").exists()
