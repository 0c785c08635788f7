"""The orchestrator's errors: what a user can fix, printed as one line with its cause."""

from __future__ import annotations


class UserError(Exception):
    """An error the user can fix (bad path, missing checkpoint ...): printed as one line."""


def cause(err: BaseException, limit: int = 200) -> str:
    """``Type: first line of the message`` of ``err``: what a one-line error keeps of its cause
    (the whole traceback goes to ``run.log``, the error being raised ``from`` it)."""
    first = next((line.strip() for line in str(err).splitlines() if line.strip()), "")
    return f"{type(err).__name__}: {first[:limit]}" if first else type(err).__name__
