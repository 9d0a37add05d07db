"""The `dxnn` command: a click group, one module per command group, one-line errors.

Commands are found by name (`COMMANDS`) and their modules imported only when asked for, so a
command pays only for what it uses.
"""

from __future__ import annotations

import importlib
import sys

import click

from .. import __version__
from ..errors import UserError

# command name -> "module:attribute" within dxnn_db.cli
COMMANDS = {
    "run": "runs:run",
    "resume": "runs:resume",
    "status": "runs:status",
    "list": "runs:list_command",
    "config": "runs:config_command",
    "delete": "manage:delete",
    "rename": "manage:rename",
    "eval": "evaluate:evaluate",
    "init": "genotypes:init",
    "show": "genotypes:show",
    "export": "genotypes:export_command",
    "import": "genotypes:import_command",
    "db": "db:db",
    "bench": "bench:bench",
    "worker": "worker:worker",
    "replay": "replay:replay",
    "sql": "analysis:sql",
    "lineage": "analysis:lineage",
    "report": "analysis:report",
    "export-phylogeny": "analysis:export_phylogeny",
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, _, attribute = COMMANDS[name].partition(":")
        return getattr(importlib.import_module(f"{__package__}.{module}"), attribute)


@click.group(
    cls=_LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(__version__, prog_name="dxnn")
def cli() -> None:
    """DXNN: evolve neural networks whose genotypes live in a database.

    The database is --db URL, else $DXNN_DB, else dxnn.sqlite in the working directory.
    """


def main(argv: list[str] | None = None) -> int:
    """Entry point: user errors are one line each on stderr and exit status 2, never a traceback."""
    try:
        code = cli.main(args=argv, prog_name="dxnn", standalone_mode=False)
    except click.ClickException as err:
        err.show()
        return 2 if isinstance(err, click.UsageError) else err.exit_code
    except click.Abort:
        click.echo("aborted", err=True)
        return 130
    except UserError as err:
        for line in str(err).splitlines():
            click.echo(f"error: {line}", err=True)
        return 2
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
