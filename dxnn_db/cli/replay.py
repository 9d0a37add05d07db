"""`dxnn replay`: a stretch of a Flatland world rendered to an animated GIF."""

from __future__ import annotations

from pathlib import Path

import click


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
@click.option("--steps", type=click.IntRange(1), default=600, show_default=True)
@click.option(
    "--every", type=click.IntRange(1), default=2, show_default=True, help="A frame every N steps."
)
@click.option("--rays", is_flag=True, help="Draw every robot's five rays.")
@click.option("--poison", type=click.IntRange(0), default=0, show_default=True)
@click.option("--plants", type=click.IntRange(0), default=10, show_default=True)
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="World seed.")
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    default=Path("replay.gif"),
    show_default=True,
)
def replay(prey_files, predator_files, steps, every, rays, poison, plants, seed, output) -> None:
    """Drop exported genotypes into a fresh Flatland world and render it as an animated GIF."""
    from ..analysis.plots import require_plotting

    require_plotting("dxnn replay")  # Pillow comes with the plot extra: fail before any work
    from ..portable import genotype_from_dict, read_file
    from ..sims.flatland.config import FlatlandConfig
    from ..sims.flatland.render import record, render_gif
    from ..sims.flatland.replay import world_of_genotypes

    if not output.parent.is_dir():
        raise click.BadParameter(f"directory {output.parent} does not exist", param_hint="-o")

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
