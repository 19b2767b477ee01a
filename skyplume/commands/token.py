"""``skyplume token``: create, list and revoke API tokens of the mission service.

The database is ``DATABASE_URL`` (as for ``skyplume serve``); migrations are
applied first, so this works on a fresh database. ``create`` prints the new
token as the last word of its output; only its SHA-256 digest is stored.
"""

from __future__ import annotations

import argparse

from skyplume.cli import CliError

HELP = "create, list or revoke API tokens (roles: viewer reads, operator writes)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--database-url", default=None, help="overrides DATABASE_URL")
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    create = sub.add_parser("create", help="create a token and print it (shown once)")
    create.add_argument("--role", choices=["viewer", "operator"], required=True)
    create.add_argument("--name", default=None, help="a label, recorded as the actor of edits")
    sub.add_parser("list", help="list tokens (never their secrets)")
    revoke = sub.add_parser("revoke", help="revoke a token by id")
    revoke.add_argument("id", type=int)


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError
    from sqlalchemy.exc import SQLAlchemyError

    from backend.core.config import Settings
    from backend.core.security import Role
    from backend.crud.errors import ServiceError
    from backend.crud.tokens import create_token, list_tokens, revoke_token
    from backend.db import migrate
    from backend.db.engine import create_db_engine, make_session_factory

    try:
        settings = (
            Settings(database_url=args.database_url) if args.database_url else Settings()
        )
    except ValidationError as exc:
        raise CliError(str(exc.errors()[0]["msg"]).removeprefix("Value error, ")) from None
    engine = create_db_engine(settings.database_url)
    try:
        migrate.upgrade(engine)
        with make_session_factory(engine)() as db:
            if args.action == "create":
                role = Role(args.role)
                name = args.name or f"{role}-token"
                row, secret = create_token(db, role=role, name=name)
                print(f"created {role} token #{row.id} ({row.name}); "
                      f"it is shown only now: {secret}")
            elif args.action == "list":
                for row in list_tokens(db):
                    revoked = f"revoked {row.revoked_at:%Y-%m-%d %H:%M}" if row.revoked_at else ""
                    print(f"{row.id:>4}  {row.role:<8}  {row.name:<30}  "
                          f"created {row.created_at:%Y-%m-%d %H:%M}  {revoked}".rstrip())
            else:
                row = revoke_token(db, args.id)
                print(f"revoked token #{row.id} ({row.name})")
    except ServiceError as exc:
        raise CliError(exc.message) from None
    except SQLAlchemyError as exc:
        raise CliError(f"database {settings.database_url}: {exc.__class__.__name__}: "
                       f"{str(exc.orig if hasattr(exc, 'orig') else exc).strip()}") from None
    finally:
        engine.dispose()
    return 0
