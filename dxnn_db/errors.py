"""Errors a user can cause: the CLI prints them as one line and exits with status 2."""


class UserError(Exception):
    """A problem with the user's input (URL, config, arguments, file): its message names the fix."""


class SchemaError(UserError):
    """The database schema is not at the revision this version of dxnn_db expects."""


class ConfigError(UserError):
    """One or more configuration problems, each a line of the message."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


class GenotypeError(UserError):
    """A genotype (a row, or a file being imported) breaks a rule of the encoding."""


class LeaseLost(UserError):
    """Another process took the run over (this one's lease had expired): this one must stop, and
    nothing it tried to write after the take-over was kept."""
