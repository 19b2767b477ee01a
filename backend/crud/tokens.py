"""API tokens: create (the secret is returned once), find, list, revoke."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import Connection, Table, bindparam, select
from sqlalchemy.orm import Session

from backend.core.security import Role, digests_equal, hash_token, new_token
from backend.crud.errors import InvalidError, NotFoundError
from backend.models import ApiToken, utcnow


def create_token(db: Session, *, role: Role, name: str) -> tuple[ApiToken, str]:
    """Store a new token's digest (commits); returns the row and the secret."""
    if not name or len(name) > 200 or "\x00" in name:
        raise InvalidError("name: 1 to 200 characters", loc=("name",))
    secret = new_token()
    row = ApiToken(name=name, role=Role(role).value, token_hash=hash_token(secret))
    db.add(row)
    db.commit()
    return row, secret


def find_token(db: Session, secret: str) -> ApiToken | None:
    """The live (not revoked) token whose secret is ``secret``."""
    digest = hash_token(secret)
    row = db.scalars(select(ApiToken).where(ApiToken.token_hash == digest)).first()
    if row is None or row.revoked_at is not None or not digests_equal(row.token_hash, digest):
        return None
    return row


@dataclass(frozen=True)
class TokenIdentity:
    """Who a live token belongs to: its id, name and role."""

    id: int
    name: str
    role: Role


_TOKENS: Table = ApiToken.__table__  # type: ignore[assignment]
_IDENTIFY = select(_TOKENS.c.id, _TOKENS.c.name, _TOKENS.c.role, _TOKENS.c.token_hash,
                   _TOKENS.c.revoked_at).where(_TOKENS.c.token_hash == bindparam("digest"))


def identify_token(db: Session | Connection, secret: str) -> TokenIdentity | None:
    """:func:`find_token` as one Core query (the per-request check; no ORM object)."""
    digest = hash_token(secret)
    row = db.execute(_IDENTIFY, {"digest": digest}).first()
    if row is None or row.revoked_at is not None or not digests_equal(row.token_hash, digest):
        return None
    return TokenIdentity(id=row.id, name=row.name, role=Role(row.role))


def list_tokens(db: Session) -> list[ApiToken]:
    return list(db.scalars(select(ApiToken).order_by(ApiToken.id)))


def revoke_token(db: Session, token_id: int) -> ApiToken:
    """Mark a token revoked (commits); revoking twice is harmless."""
    row = db.get(ApiToken, token_id)
    if row is None:
        raise NotFoundError(f"token {token_id} not found")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
        db.commit()
    return row
