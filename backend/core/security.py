"""API tokens: random bearer secrets stored only as their SHA-256 digest.

A token is ``skp_`` followed by 32 random bytes (URL-safe base64). The database
keeps ``sha256(token)`` in hex; looking a token up means hashing what the client
sent and finding that digest. The digest comparison is constant-time.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from enum import StrEnum

TOKEN_PREFIX = "skp_"
TOKEN_BYTES = 32


class Role(StrEnum):
    """What a token may do: ``viewer`` reads, ``operator`` reads and writes."""

    viewer = "viewer"
    operator = "operator"

    def allows(self, needed: Role) -> bool:
        return self is Role.operator or needed is Role.viewer


def new_token() -> str:
    """A fresh random token (shown once, never stored)."""
    return TOKEN_PREFIX + secrets.token_urlsafe(TOKEN_BYTES)


def hash_token(token: str) -> str:
    """Hex SHA-256 digest of ``token`` (what the database stores)."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def digests_equal(a: str, b: str) -> bool:
    """Constant-time comparison of two hex digests."""
    return hmac.compare_digest(a.encode("ascii", "replace"), b.encode("ascii", "replace"))
