"""Polling for the end-to-end tests: wait until a condition holds, or fail saying what.

On ``sys.path`` through pytest's ``pythonpath`` setting (pyproject.toml), so test
modules import it as ``from polling import wait_until`` under
``--import-mode=importlib``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any


def wait_until(predicate: Callable[[], Any], timeout_s: float = 10.0,
               what: str = "condition", *, interval_s: float = 0.05,
               retry_on: tuple[type[BaseException], ...] = ()) -> Any:
    """Poll ``predicate`` until it returns a truthy value and return that value.

    Raises ``AssertionError`` naming ``what`` after ``timeout_s``. Exceptions of the
    types in ``retry_on`` (e.g. a server not listening yet) count as "not yet".
    """
    deadline = time.monotonic() + timeout_s
    while True:
        with contextlib.suppress(*retry_on):
            value = predicate()
            if value:
                return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_s} s")
        time.sleep(interval_s)
