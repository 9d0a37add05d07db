"""Errors the CLI prints as one line: a user's mistake (exit status 2) or a fault of the machine
or its environment (exit status 3)."""


class UserError(Exception):
    """A problem with the user's input (URL, config, arguments, file): its message names the fix."""


class SchemaError(UserError):
    """The database schema is not at the revision this version of dxnn_db expects."""


class ConfigError(UserError):
    """One or more configuration problems, each a line of the message."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))

    def __reduce__(self):  # pickled (a helper process's error): the problems, not the message
        return type(self), (self.problems,)


class GenotypeError(UserError):
    """A genotype (a row, or a file being imported) breaks a rule of the encoding."""


class LeaseLost(UserError):
    """Another process took the run over (this one's lease had expired): this one must stop, and
    nothing it tried to write after the take-over was kept."""


class FaultError(Exception):
    """A fault of the machine or environment, not of the input: a read-only or full disk, a
    database server gone away. Its message names the cause and what to do; nothing committed is
    lost, so the same command (or `dxnn resume`) works once the fault is cleared. Exit status 3."""


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled as Ctrl-C is: the command stops, nothing committed is lost; the
    exit status is 128 + the signal's number (the shell's convention)."""

    def __init__(self, number: int):
        import signal

        self.number = number
        self.name = signal.Signals(number).name
        self.status = 128 + number
        super().__init__(self.name)

    def __reduce__(self):  # rebuilt from the number (its args hold the name)
        return Interrupted, (self.number,)


class FitnessError(UserError):
    """The user's fitness function raised: the message names the function, the agent it was
    evaluating and the exception's last line. Raised during a tuning phase, before that phase's
    results are written, so the population resumes once the function is fixed."""
