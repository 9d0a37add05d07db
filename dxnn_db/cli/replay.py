"""`dxnn replay`: a stretch of a Flatland world rendered to an animated GIF — exported genotypes
dropped into a fresh world, or a stored steady-state run stepped again as it happened."""

from __future__ import annotations

from pathlib import Path

import click

from .common import db_option

# The options that build a fresh world (--prey/--predator mode); a stored run has its own world.
FRESH_WORLD = ("prey_files", "predator_files", "poison", "plants", "seed")


@click.command()
@click.option(
    "--prey",
    "prey_files",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Exported genotype of a prey (repeat for more; a file may be given twice).",
)
@click.option(
    "--predator",
    "predator_files",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Exported genotype of a predator (repeat for more).",
)
@click.option(
    "--run",
    "run_name",
    metavar="NAME",
    help="A stored steady-state run to replay (read-only) instead of genotype files.",
)
@click.option(
    "--at",
    type=int,
    metavar="EVALUATIONS",
    help="With --run: start at the kept checkpoint at or before this many evaluations "
    "(default: the last one before the run's end).",
)
@click.option("--steps", type=click.IntRange(1), default=600, show_default=True)
@click.option(
    "--every", type=click.IntRange(1), default=2, show_default=True, help="A frame every N steps."
)
@click.option("--rays", is_flag=True, help="Draw every robot's five rays.")
@click.option(
    "--poison", type=click.IntRange(0), default=0, show_default=True, help="Fresh world: poison."
)
@click.option(
    "--plants", type=click.IntRange(0), default=10, show_default=True, help="Fresh world: plants."
)
@click.option(
    "--seed", type=click.IntRange(0), default=0, show_default=True, help="Fresh world: its seed."
)
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    default=Path("replay.gif"),
    show_default=True,
)
@db_option
@click.pass_context
def replay(
    ctx,
    prey_files,
    predator_files,
    run_name,
    at,
    steps,
    every,
    rays,
    poison,
    plants,
    seed,
    output,
    db_url,
) -> None:
    """Render a Flatland world as an animated GIF: exported genotypes (--prey/--predator) in a
    fresh world, or a stretch of a stored steady-state run (--run), replayed exactly."""
    from ..analysis.plots import require_plotting
    from ..errors import UserError

    require_plotting("dxnn replay")  # Pillow comes with the plot extra: fail before any work
    if not output.parent.is_dir():
        raise click.BadParameter(f"directory {output.parent} does not exist", param_hint="-o")
    if run_name is None:
        if at is not None:
            raise UserError("--at chooses where a stored run's replay starts: give --run NAME too")
        _fresh_world(prey_files, predator_files, steps, every, rays, poison, plants, seed, output)
        return
    given = [
        name
        for name in FRESH_WORLD
        if ctx.get_parameter_source(name) != click.core.ParameterSource.DEFAULT
    ]
    if given:
        options = ", ".join(f"--{name.removesuffix('_files')}" for name in given)
        raise UserError(
            f"--run replays a stored run in its own world: drop {options} (they build a fresh "
            "world from genotype files)"
        )
    _stored_run(db_url, run_name, at, steps, every, rays, output)


def _fresh_world(prey_files, predator_files, steps, every, rays, poison, plants, seed, output):
    from ..portable import genotype_from_dict, read_file
    from ..sims.flatland.config import FlatlandConfig
    from ..sims.flatland.render import record, render_gif
    from ..sims.flatland.replay import world_of_genotypes

    def genotypes(files):
        loaded = []
        for file in files:
            document = read_file(file)
            loaded.append(genotype_from_dict(document, file.stem, str(file)))
        return loaded

    config = FlatlandConfig(plants=plants, poison=poison)
    world = world_of_genotypes(
        genotypes(prey_files), genotypes(predator_files), config=config, seed=seed
    )
    frames = record(world, steps, every=every, rays=rays)
    render_gif(frames, output, config=config)
    click.echo(f"wrote {len(frames)} frames ({steps} steps) to {output}")


def _stored_run(db_url, name, at, steps, every, rays, output):
    from ..errors import FaultError
    from ..evolution.replay import RunReplay
    from ..sims.flatland.render import render_gif, snapshot
    from .common import opened

    # `replay` is one of common.READING: the database is opened read-only (SQLite opens the file
    # read-only, PostgreSQL sessions allow only read-only transactions), so whatever happens a
    # replay writes nothing, and a run going on in it is not disturbed.
    replay = RunReplay(opened(db_url), name, at)
    for warning in replay.warnings:
        click.echo(f"warning: {warning}", err=True)

    def frame():
        caption = (
            f"{name} ({replay.scape})   evaluation {replay.evaluations:,} of "
            f"{replay.max_evaluations:,}   "
            f"(replayed from {replay.start_evaluations:,})"
        )
        return snapshot(replay.world, rays, caption)

    frames = [frame()]
    taken = 0
    while taken < steps and replay.step() is not None:
        taken += 1
        if taken % every == 0:
            frames.append(frame())
    render_gif(frames, output, config=replay.world.config)
    click.echo(
        f"wrote {len(frames):,} frames ({taken:,} steps of {name}, from evaluation "
        f"{replay.start_evaluations:,} at step {replay.start_step:,}, to evaluation "
        f"{replay.evaluations:,}) to {output}"
    )
    if replay.stopped is not None:
        click.echo(f"stopped after {taken:,} of {steps:,} steps: {replay.stopped}")
    check = replay.check()
    if not check.faithful:
        raise FaultError(
            f"the replay differs from the stored run from evaluation {check.first_difference:,} "
            "on (another version of pymunk, numpy or dxnn_db than the run's?): the GIF shows a "
            "world the run did not have"
        )
    unstored = check.replayed - check.compared
    if not check.replayed:
        click.echo("no life ended in this stretch")
    elif unstored:
        click.echo(
            f"{check.compared:,} of the {check.replayed:,} lives it replayed are the stored "
            "ones; the run has not stored the others yet (it writes them at its next checkpoint)"
        )
    elif check.replayed == 1:
        click.echo("the life it replayed is the stored one")
    else:
        click.echo(f"the {check.replayed:,} lives it replayed are the stored ones")
