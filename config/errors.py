"""Exceptions shared by the library and the CLI, each mapped to one documented exit code."""

EXIT_OK = 0
EXIT_REFUSED = 1  # the board refused a command or reported a fault
EXIT_USAGE = 2  # bad usage or bad input (nothing was sent or moved)
EXIT_LINK = 3  # link failure or timeout


class EdarmError(Exception):
    """Base class; `exit_code` is what the CLI exits with."""

    exit_code = EXIT_REFUSED


class UsageError(EdarmError, ValueError):
    """Bad input from the user: caught before anything is sent to the board."""

    exit_code = EXIT_USAGE


class BoardRefused(EdarmError):
    """The board answered with an error code, or a fault is latched."""

    exit_code = EXIT_REFUSED

    def __init__(self, message, code=None):
        super().__init__(message)
        self.code = code


class LinkError(EdarmError):
    """No usable link: port missing, timeout, too many retransmissions."""

    exit_code = EXIT_LINK
