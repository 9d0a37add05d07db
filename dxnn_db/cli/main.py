"""The `dxnn` command: a click group, one module per command group, one-line errors.

Commands are found by name (`COMMANDS`) and their modules imported only when asked for, so a
command pays only for what it uses.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress

import click

from .. import __version__
from ..errors import FaultError, Interrupted, UserError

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
@click.option(
    "--db",
    "db_url",
    metavar="URL",
    default=None,
    help="Database URL for the command that follows (as its own --db, which wins if both given).",
)
def cli(db_url: str | None) -> None:
    """DXNN: evolve neural networks whose genotypes live in a database.

    The database is --db URL (before or after the command), else $DXNN_DB, else dxnn.sqlite in
    the working directory.
    """
    if db_url is not None:
        # Every command's --db falls back to $DXNN_DB: the group's --db is that default, for this
        # process and the processes it starts.
        os.environ["DXNN_DB"] = db_url


def main(argv: list[str] | None = None) -> int:
    """Entry point: errors are one line each on stderr, never a traceback; exit status 2 for a
    user's mistake, 3 for a fault of the machine (full or read-only disk, database server gone),
    128 + N when stopped by signal N (130 Ctrl-C, 129 SIGHUP, 143 SIGTERM)."""
    args = sys.argv[1:] if argv is None else list(argv)
    if argv is None:  # the `dxnn` process itself (not a caller's main([...]))
        _exit_quickly()
    _working_directory_importable()
    with _environment_kept("DXNN_DB"):  # `dxnn --db URL …` sets it for one command
        return _main(args)


def _exit_quickly() -> None:
    """Skip the interpreter's last collection of garbage at exit: over the objects numba and
    SQLAlchemy make it took 0.3-0.6 s after the command was done. Registered first, it runs after
    every other exit handler; each store is closed by then, objects that are not in a cycle are
    still freed one by one, and the process's end gives back the rest (benchmarks/startup.py)."""
    atexit.register(gc.freeze)


@contextmanager
def _environment_kept(name: str) -> Iterator[None]:
    before = os.environ.get(name)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = before


def _main(args: list[str]) -> int:
    try:
        # As click's Command.main(standalone_mode=False) does, but without turning Ctrl-C into
        # click.Abort (a blank line and "aborted"): an interrupted command says what it was.
        with _signals_interrupt(_command_of(args)), cli.make_context("dxnn", args) as context:
            code = cli.invoke(context)
    except click.exceptions.Exit as exit_:  # --help, --version, ctx.exit(N)
        return exit_.exit_code
    except SystemExit as exit_:  # a run that said how it was interrupted (cli/runs.py)
        if isinstance(exit_.code, int) and exit_.code > 128:
            _interrupt_handled()
        raise
    except BrokenPipeError:  # `dxnn sql … | head`: the reader left; nothing more to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush cannot fail
        return 1
    except click.ClickException as err:
        err.show()
        return 2 if isinstance(err, click.UsageError) else err.exit_code
    except click.Abort:
        click.echo("aborted", err=True)
        return 130
    except UserError as err:
        return _error(err, 2)
    except FaultError as err:
        return _error(err, 3)
    except KeyboardInterrupt as err:
        status = err.status if isinstance(err, Interrupted) else 130
        what = f" ({err.name})" if isinstance(err, Interrupted) else ""
        click.echo(
            f"interrupted{what}; nothing committed is lost: the same command again continues",
            err=True,
        )
        _interrupt_handled()
        return status
    except Exception as err:
        fault = _fault(err)
        if fault is None:
            raise
        return _error(fault, 3)
    return code if isinstance(code, int) else 0


def _working_directory_importable() -> None:
    """Modules in the working directory import, as under `python -m`: `dxnn run
    function:my_fitness:f` or `my_scapes:Parity` beside the user's files needs no PYTHONPATH.
    Appended, not prepended as `python -m` does, so a file there never shadows an installed
    module; worker processes inherit the path."""
    here = os.getcwd()
    if not any(entry in ("", here) for entry in sys.path):
        sys.path.append(here)


def _interrupt_handled() -> None:
    """Make the interpreter forget the interrupt we handled. CPython remembers a
    KeyboardInterrupt that left code run by exec() of a string (SQLAlchemy, dataclasses and numba
    generate code that way) and, at exit, kills the process with SIGINT instead of exiting with
    our status; the next exec() of a string clears that memory."""
    exec("pass")  # noqa: S102 - a constant string: see above


def _error(err: Exception, status: int) -> int:
    for line in str(err).splitlines():
        click.echo(f"error: {line}", err=True)
    return status


def _fault(err: Exception) -> FaultError | None:
    """A fault of the machine that reached here (a full disk, the server gone) as one line."""
    from ..store import fault_of
    from .common import last_store

    return fault_of(err, last_store())


def _command_of(args: list[str]) -> str | None:
    """The command's name: the first word that is neither an option nor the group's --db URL."""
    words = iter(args)
    for word in words:
        if word == "--db":
            next(words, None)
        elif not word.startswith("-"):
            return word
    return None


@contextmanager
def _signals_interrupt(command: str | None) -> Iterator[None]:
    """SIGTERM and SIGHUP stop a command as Ctrl-C does (KeyboardInterrupt: transactions roll
    back, a run says how to resume), with exit status 128 + N. Helper processes (forked from the
    fork server or spawned, so without this handler) are sent the same signal, as a terminal's
    Ctrl-C reaches them all.
    `dxnn worker` has its own handlers (finish the job, then stop)."""
    if command == "worker" or threading.current_thread() is not threading.main_thread():
        yield
        return
    numbers = (signal.SIGTERM, signal.SIGHUP)
    previous = {number: signal.getsignal(number) for number in numbers}

    def on_signal(number: int, _frame) -> None:
        import multiprocessing

        for each in numbers:  # a second signal ends the process at once
            signal.signal(each, signal.SIG_DFL)
        for child in multiprocessing.active_children():
            with suppress(ProcessLookupError):
                os.kill(child.pid, number)
        raise Interrupted(number)

    for number in numbers:
        signal.signal(number, on_signal)
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)


if __name__ == "__main__":
    sys.exit(main())
