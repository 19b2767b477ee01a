"""Shared API types: UTC datetimes, cursor pages, cursors."""

from __future__ import annotations

import base64
import binascii
import json
import math
from datetime import UTC, datetime
from typing import Annotated, Generic, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

T = TypeVar("T")


def _as_utc(value: datetime) -> datetime:
    # SQLite hands back naive datetimes; everything stored is UTC.
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


UtcDatetime = Annotated[datetime, AfterValidator(_as_utc)]


class PublicModel(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class Page(BaseModel, Generic[T]):
    """One page of a list; pass ``next_cursor`` as ``cursor`` for the next one.

    ``next_cursor`` is ``null`` on the last page.
    """

    items: list[T]
    next_cursor: str | None = Field(
        default=None, description="opaque; pass as `cursor` to get the next page"
    )


class CursorError(ValueError):
    """A ``cursor`` query parameter that this server did not hand out."""


def encode_cursor(*parts: float | int) -> str:
    raw = json.dumps(list(parts), separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str, *, kinds: tuple[type, ...]) -> tuple[float | int, ...]:
    """Parse a cursor made by :func:`encode_cursor` with parts of types ``kinds``."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        parts = json.loads(raw)
    except (binascii.Error, ValueError, UnicodeDecodeError):
        raise CursorError("cursor: not a cursor from this API") from None
    if not isinstance(parts, list) or len(parts) != len(kinds):
        raise CursorError("cursor: not a cursor from this API")
    out: list[float | int] = []
    for part, kind in zip(parts, kinds):
        if isinstance(part, bool) or not isinstance(part, int | float):
            raise CursorError("cursor: not a cursor from this API")
        if kind is int and (not isinstance(part, int) or not 0 <= part < 2**63):
            raise CursorError("cursor: not a cursor from this API")
        if kind is float and not math.isfinite(float(part)):
            raise CursorError("cursor: not a cursor from this API")
        out.append(kind(part))
    return tuple(out)
