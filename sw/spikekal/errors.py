"""The one exception type for bad user input: the CLI prints it as one line and exits 2."""


class UserError(Exception):
    """Bad input a user can fix (unknown name, malformed file, value out of range).

    The message must name the problem, e.g. the field and its allowed range.
    ``status`` is the process exit status the CLI uses.
    """

    def __init__(self, message: str, status: int = 2):
        super().__init__(message)
        self.status = status


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP while a command runs: handled as Ctrl-C is (the temporary
    outputs removed, kept traces whole), with the signal's own exit status."""

    def __init__(self, signum: int, name: str):
        super().__init__(name)
        self.signum, self.name = signum, name
