"""Error responses documented in the OpenAPI schema."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel


class ErrorMessage(BaseModel):
    """``{"detail": "..."}``: what went wrong, in words."""

    detail: str


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for a route: each code with the :class:`ErrorMessage` body."""
    text = {
        401: "no or unknown bearer token",
        403: "the token's role may not do this",
        404: "no such mission / checkpoint / result",
        409: "not allowed in the mission's current status",
        501: "not available in this server (no agent supervisor)",
        503: "the agent supervisor failed",
    }
    return {code: {"model": ErrorMessage, "description": text[code]} for code in codes}


READ = errors(401, 404)
WRITE = errors(401, 403, 404, 409)
