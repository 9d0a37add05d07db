"""`dxnn eval`'s subject: a stored agent (POPULATION/SERIAL, or POPULATION for its champion, as
`dxnn show` finds it) or an exported genotype file, with what was claimed for it; the test itself
is sims/retest.py and knows nothing of the database."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sqlalchemy import select

from ..config import from_stored, resolve
from ..models import Tuning
from ..models.convert import load_genotype
from ..rng import Purpose, generator
from ..sims.retest import agreement, retest
from .queries import find_agent


def is_genotype_file(subject: str) -> bool:
    return subject.endswith(".json") or Path(subject).is_file()


def evaluate_subject(
    store, subject: str, sets: tuple[str, ...] = (), episode_seed: int | None = None
) -> dict[str, Any]:
    """The task's test of `subject`, beside the figures stored (or exported) with it and which
    of them it reproduced. A stored agent's episode seed is its last tuning phase's (so a random
    scape sees the episode its stored fitness came from); a file's is 0 unless given."""
    if is_genotype_file(subject):
        return _of_file(Path(subject), sets, episode_seed)
    if sets:
        from ..errors import UserError

        raise UserError(
            "--set applies to a genotype file; a stored agent is tested with its population's "
            "stored scape options"
        )
    with store.read() as session:
        population, agent = find_agent(session, subject)
        label = f"{population.name}/{agent.serial}"
        genotype = load_genotype(session, agent.id, label)
        config = from_stored(population.scape, population.config)
        last = session.execute(
            select(Tuning.generation, Tuning.fitness, Tuning.champion_test)
            .where(Tuning.agent_id == agent.id)
            .order_by(Tuning.generation.desc())
            .limit(1)
        ).first()
        seed, serial, scape = population.seed, agent.serial, population.scape
    if episode_seed is None:
        episode_seed = (
            0
            if last is None
            else int(generator(seed, last.generation, serial, Purpose.EPISODE).integers(2**63 - 1))
        )
    result = retest(genotype, scape, config.scape, config.weight_clamp, episode_seed)
    stored = {
        "fitness": agent.fitness,
        "champion_test": last.champion_test if last is not None else None,
        "tuning_generation": last.generation if last is not None else None,
    }
    return {"agent": label, **result, "stored": stored, "reproduced": agreement(result, stored)}


def _of_file(path: Path, sets: tuple[str, ...], episode_seed: int | None) -> dict[str, Any]:
    from ..portable import evolved_under, genotype_from_dict, read_file, scape_of

    document = read_file(path)
    scape = scape_of(document, str(path))
    genotype = genotype_from_dict(document, path.stem, str(path))
    config = resolve(scape, sets=sets, first=[(str(path), evolved_under(document, str(path)))])
    seed = 0 if episode_seed is None else episode_seed
    result = retest(genotype, scape, config.scape, config.weight_clamp, seed)
    source = document.get("source") or {}
    stored = {"fitness": source.get("fitness") if isinstance(source, dict) else None}
    if stored["fitness"] is not None and not (
        isinstance(stored["fitness"], int | float) and math.isfinite(stored["fitness"])
    ):
        stored["fitness"] = None
    return {
        "file": str(path),
        "scape_options": dict(config.scape),
        **result,
        "stored": stored,
        "reproduced": agreement(result, stored),
    }
