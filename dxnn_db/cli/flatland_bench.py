"""`dxnn bench flatland`: the paper's §8 experiments — seeded runs of each version, its Figs 11-16
as PNGs and a table beside the paper's claims.

Each version is an ordinary batch (evolution/experiments.py), its runs named
`bench-SCAPE-KEY-SEED`, so the same command again reuses the finished runs and resumes the others;
`--report-only` reports what is finished without creating or running anything (a batch another
process is running can be looked at while it runs).

bench.py registers this command; the batch options are cli/common.py's, as bench.py's are.
"""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import UserError
from .common import (
    batch_executor_option,
    batch_seed_option,
    batch_workers_option,
    db_option,
    echo_json,
    format_option,
    opened,
    run_batches,
    set_option,
)

# The keys each version sets: a --set of one of them would make two versions the same runs.
VERSION_KEYS = (("population_size",), ("scape", "sensors"))


@click.command("flatland")
@click.option(
    "--experiment",
    required=True,
    metavar="food|poison|predprey",
    help="food gathering (§8.2), dangerous food gathering (§8.3) or predators vs prey (§8.4).",
)
@click.option(
    "--runs",
    type=click.IntRange(1),
    default=10,
    show_default=True,
    help="Runs per version (the paper made 10).",
)
@click.option(
    "--versions",
    metavar="KEY,…",
    default=None,
    help="A subset of the versions, e.g. p10-range+color,p10-range (default: all; food and "
    "poison: p10-range+color, p10-range, p20-range+color, p20-range; predprey: the p10 two).",
)
@batch_seed_option
@batch_workers_option
@batch_executor_option
@set_option
@db_option
@click.option(
    "-o",
    "--output-dir",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Where the PNGs go (default: bench-flatland-EXPERIMENT).",
)
@format_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option(
    "--report-only",
    is_flag=True,
    help="Create and run nothing: report the runs already finished.",
)
def flatland(
    experiment,
    runs,
    versions,
    seed,
    workers,
    executor,
    sets,
    db_url,
    out_dir,
    output,
    quiet,
    report_only,
) -> None:
    """Flatland (paper §8): RUNS seeded runs of each version of EXPERIMENT, the paper's
    Figs 11-16 as PNGs (mean over runs, band min-max) and a table beside its claims."""
    from ..analysis import flatland as fl
    from ..analysis.plots import require_plotting, warm_up
    from ..analysis.tables import format_table
    from ..config import parse_set, resolve
    from ..evolution import experiments

    chosen = fl.experiment(experiment)
    picked = fl.choose_versions(chosen, versions)
    for assignment in sets:
        _refuse_version_keys(parse_set, assignment)
    batches = {
        version: experiments.Batch(
            chosen.scape,
            resolve(chosen.scape, sets=[*version.sets, *sets]),
            tuple(range(seed, seed + runs)),
        )
        for version in picked
    }
    require_plotting()  # before any run: the plots are half of the result
    directory = out_dir or Path(f"bench-flatland-{experiment}")
    try:  # now, not after hours of runs
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(
            f"cannot make the plots' directory {directory}: {err.strerror} (choose -o DIR)"
        ) from None
    store = opened(db_url, read_only=report_only)
    seconds = 0.0
    if not report_only:
        seconds = run_batches(
            store,
            list(batches.values()),
            workers,
            quiet or output == "json",
            executor,
            evaluations=True,
            on_idle=warm_up,  # the plots' imports while the last runs end elsewhere
        )
    with store.read() as session:
        found = {v: fl.load_runs(session, b.names) for v, b in batches.items()}
    by_version = {v: [found[v][n] for n in b.names if n in found[v]] for v, b in batches.items()}
    summaries = [
        fl.summarise(version, species, by_version[version], runs)
        for version in picked
        for species in chosen.species
    ]
    plots = fl.render(chosen, by_version, directory)
    budget = batches[picked[0]].config.max_evaluations
    if output == "json":
        echo_json(
            fl.bench_document(chosen, batches, found, by_version, summaries, budget, seconds, plots)
        )
        return
    click.echo(
        f"{chosen.scape}: {chosen.title.lower()} (paper {chosen.section}), "
        f"{budget:,} evaluations per run (paper: {chosen.budget:,}), "
        f"{runs} run{'s' if runs != 1 else ''} per version from seed {seed}"
        + ("; report only" if report_only else f"; {seconds:.0f} s wall time for this invocation")
    )
    for version, batch in batches.items():
        waiting = [_waiting(found[version], name, budget) for name in batch.names]
        waiting = [w for w in waiting if w]
        if waiting:
            click.echo(f"  {version.key}: not finished: {'; '.join(waiting)}")
    header, rows = fl.table(chosen, summaries)
    click.echo(format_table(header, rows, left=(0, len(header) - 1)))
    click.echo(
        "adaptation: the first 500-evaluation point from which the mean fitness stays at "
        f"least {fl.ADAPTATION_GAIN:g} above its first point for {fl.ADAPTATION_HOLD} points "
        "(never otherwise); diversity from the first point where every run's Total "
        "Population Set is full (docs/flatland.md)"
    )
    click.echo(f"plots (mean over finished runs, band {fl.BAND}): {', '.join(map(str, plots))}")


def _refuse_version_keys(parse_set, assignment: str) -> None:
    """A --set of population_size or scape.sensors would make the versions lie (or coincide)."""
    try:
        path, value = parse_set(assignment)
    except UserError:
        return  # resolve() reports a malformed assignment with the others
    touches = tuple(path) in VERSION_KEYS or (
        tuple(path) == ("scape",) and isinstance(value, dict) and "sensors" in value
    )
    if touches:
        raise UserError(
            f"--set {assignment}: each version sets population_size and scape.sensors itself; "
            "choose versions with --versions instead"
        )


def _waiting(runs: dict, name: str, budget: int) -> str | None:
    run = runs.get(name)
    if run is None:
        return f"{name} not started"
    if run.finished:
        return None
    return f"{name} at {run.evaluations:,} of {budget:,} evaluations"
