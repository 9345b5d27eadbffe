"""The two kinds of expected failure; the command line maps each to one exit status.

Anything else is a programming error and keeps its traceback.
"""

__all__ = ["RunFailed", "UserError"]


class UserError(Exception):
    """Something the user can fix (a config, a store, an option): one line, exit status 2."""


class RunFailed(Exception):
    """A run that failed for a reason outside the job (a task raised, no scheduler): status 1."""
