"""The kinds of expected failure; the command line maps each to one exit status.

Anything else is a programming error and keeps its traceback.
"""

__all__ = [
    "ConfigError",
    "Interrupted",
    "RunFailed",
    "SchedulerLost",
    "StoreDamaged",
    "UserError",
]


class UserError(Exception):
    """Something the user can fix (a config, a store, an option): one line, exit status 2."""


class ConfigError(UserError, ValueError):
    """A job config that cannot be used; the message starts with the dotted field path."""


class RunFailed(Exception):
    """A run that failed for a reason outside the job (a task raised, no scheduler): status 1."""


class SchedulerLost(RunFailed):
    """The scheduler went away mid-run (killed, or its host gone); finished tiles are kept."""


class StoreDamaged(Exception):
    """Data in a store cannot be read back, or contradicts itself: exit status 3.

    `dpfractal verify STORE --repair` finds and recomputes the damaged tiles.
    """


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM reached the driver; `store` names the run under way, if any."""

    def __init__(self, signal_number: int) -> None:
        super().__init__(signal_number)
        self.signal_number = signal_number
        self.store: str | None = None
