"""`dxnn eval`: re-run the task's test on a stored agent or an exported genotype file."""

from __future__ import annotations

import click

from .common import db_option, echo_json, format_option, opened, set_option


@click.command(name="eval")
@click.argument("subject", metavar="AGENT|FILE.json")
@set_option
@click.option(
    "--episode-seed",
    type=click.IntRange(0, 2**63 - 1),
    help="Episode seed of a random scape (default: a stored agent's last tuning phase's; a "
    "file's 0).",
)
@format_option
@db_option
@click.pass_context
def evaluate(ctx, subject, sets, episode_seed, output, db_url) -> None:
    """Re-run the task's test on AGENT (POPULATION/SERIAL, or POPULATION for its champion) or an
    exported FILE.json, and print it beside the stored figures: double pole, one evaluation, the
    100,000-step run and the 625-start generalization score (damped: the champion test); xor,
    the four outputs and the fitness; other scapes, the fitness of one evaluation. Exit status
    1 when a stored figure is not reproduced."""
    from ..analysis.retest import evaluate_subject, is_genotype_file

    store = None if is_genotype_file(subject) else opened(db_url)
    result = evaluate_subject(store, subject, tuple(sets), episode_seed)
    if output == "json":
        echo_json(result)
    else:
        for line in _lines(result):
            click.echo(line)
    if not all(result["reproduced"].values()):
        ctx.exit(1)


def _lines(result: dict) -> list[str]:
    what = result.get("agent") or result["file"]
    lines = [
        f"{what} on {result['scape']}: fitness {result['fitness']:.6g}, "
        + ("solved" if result["solved"] else "not solved")
    ]
    if "long_run" in result:
        lines.append(f"100,000-step run from the standard start: {result['long_run']:,} steps")
        lines.append(
            f"generalization: {result['generalization']} of 625 starts balanced for 1,000 steps"
        )
    if "champion_test" in result:
        test = result["champion_test"]
        lines.append(
            "champion test (100,000 steps, then 200 of the 625 starts): "
            + ("passed" if test["passed"] else "failed")
        )
    if "boxes" in result:
        lines += _boxes_lines(result["boxes"])
    for o in result.get("outputs", []):
        inputs = ", ".join(f"{x:+g}" for x in o["inputs"])
        lines.append(f"  ({inputs}) -> {o['output']:+.6f}  target {o['target']:+g}")
    stored, reproduced = result["stored"], result["reproduced"]
    if reproduced:
        figures = ", ".join(
            f"{key} {'as stored' if same else 'DIFFERS'}" for key, same in reproduced.items()
        )
        source = "stored" if "agent" in result else "in the file"
        lines.append(f"against the figures {source}: {figures}")
        if not all(reproduced.values()):
            lines.append(f"stored: {stored}")
    return lines


def _boxes_lines(boxes: dict) -> list[str]:
    """A boxes agent's mean distance errors (11×11 cells) per field side it was decoded at."""
    sides = boxes.get("scaled") or {"11": boxes["11"]}
    lines = ["mean distance to the big box (11×11 cells), training 75 / generalization set:"]
    for side, measured in sides.items():
        train, general = measured["train"], measured["generalization"]
        lines.append(
            f"  {side}×{side}: {train['mean_distance']:.3f} / {general['mean_distance']:.3f} "
            f"({general['trials']:,} pairs)"
        )
    if "tied_train_answers" in boxes["11"]:
        lines.append(
            f"  training trials answered by tied outputs: {boxes['11']['tied_train_answers']:.0%}"
        )
    return lines
