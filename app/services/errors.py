"""What the dashboard's services refuse, in the domain's words; `app.errors` alone turns them into HTTP.

Every error carries the request field it is about and a message that starts with that field.
"""
from __future__ import annotations


class DomainError(Exception):
    """A request the services refuse; ``field`` names what is wrong."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field
        self.message = message if message.startswith(f"{field}:") else f"{field}: {message}"


class Invalid(DomainError):
    """A value that is not allowed (a state, a utility, a parameter, a limit per request)."""


class NotFound(DomainError):
    """Something named that does not exist (an agent, a run, a checkpoint, a timeline)."""


class BadPath(DomainError):
    """A path that cannot name a folder inside the checkpoints folder."""


class OutsideFolder(DomainError):
    """A path that leads outside the checkpoints folder (a symbolic link)."""


class Busy(DomainError):
    """Something that cannot be done yet (a run still saving its checkpoint)."""


class LimitReached(DomainError):
    """A server-wide limit is reached (runs training at once)."""


class Unavailable(DomainError):
    """The machine cannot do it now (no process could be started)."""
