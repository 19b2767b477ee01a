"""Errors the service layer raises; the API maps each to one HTTP status."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, ParamSpec, TypeVar

from sqlalchemy.orm import Session

P = ParamSpec("P")
R = TypeVar("R")


class ServiceError(Exception):
    """Base class; ``status_code`` is what the REST API answers."""

    status_code = 400

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFoundError(ServiceError):
    status_code = 404


class ConflictError(ServiceError):
    """The request is valid but not in the mission's current state (e.g. running)."""

    status_code = 409


class NotAvailableError(ServiceError):
    """A capability this server does not have (yet), e.g. no agent supervisor."""

    status_code = 501


class UpstreamError(ServiceError):
    """The agent supervisor failed to carry out a launch or command."""

    status_code = 503


class InvalidError(ServiceError):
    """Invalid input; ``loc`` names the field like FastAPI's validation errors."""

    status_code = 422

    def __init__(self, message: str, *, loc: Sequence[str | int] = ("body",)) -> None:
        super().__init__(message)
        self.loc = tuple(loc)


def rollback_on_error(func: Callable[P, R]) -> Callable[P, R]:
    """End the transaction of the session (first argument) when ``func`` raises.

    A write takes the mission's row lock first; an error after that must not
    leave the lock held (SQLite would block every other writer).
    """

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except BaseException:
            db: Any = args[0]
            if isinstance(db, Session):
                db.rollback()
            raise

    return wrapper
