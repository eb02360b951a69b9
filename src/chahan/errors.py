"""Errors a user can cause, and which the command line turns into one line and exit status 2."""


class UserError(Exception):
    """Bad input from outside the program: a config value, a trace file, a command-line value.

    The message is one line that names the file, key or line, the bad value and what
    is allowed. ``chahan`` prints it as ``chahan: error: <message>`` and exits with 2.
    """

    exit_status = 2


class ConfigError(UserError):
    """A configuration key, type or value that is not allowed."""


class TraceError(UserError):
    """A trace file that cannot be read: missing column, bad number, time going backwards..."""


class DeviceError(UserError):
    """An input device that is missing, not permitted, or gone."""
