"""How the Total Population Set's diversity depends on what counts as a distinct agent.

    python benchmarks/flatland_diversity.py --db URL

For every finished Flatland run in the database: its final Total Population Set per species (the
living agents and the dead pool's members when it ended, paper §8.2.2), and the number of
distinct agents in it under three fingerprints, from coarse to fine:
- neurons: the neuron count alone;
- ours (spec §7, `fingerprint_of`, what `world_stat.diversity` counts): links from sensors,
  actuator fan-in, neuron count and the set of activation functions;
- topology: ours plus the multiset of the neurons' shapes (activation, learning rule, links in
  from sensors, from neurons of the same cycle and from the last cycle): two agents differ as soon
  as one neuron is wired or computes differently (weights left out: they are tuned, not evolved
  topology).
Prints, per run version (population size x seed sensors), the mean (min-max) over runs of each
count beside the set's size and the paper's figure (l. 542: 14-18 at P-10, 30-38 at P-20).
"""

from __future__ import annotations

import argparse
import statistics
from collections import Counter, defaultdict

from sqlalchemy import or_, select

from dxnn_db.config import from_stored
from dxnn_db.models import Agent, PoolEntry, Population
from dxnn_db.models.convert import fingerprint_of, load_genotype
from dxnn_db.store import Store

PAPER = {10: "14-18", 20: "30-38"}  # distinct agents of the set (paper l. 542)


def neuron_shapes(genotype) -> str:
    """The multiset of its neurons' shapes, as one sorted string."""
    layer = {n.number: n.layer for n in genotype.neurons}
    shapes = Counter()
    for neuron in genotype.neurons:
        links = [s for s in genotype.synapses if s.to_neuron == neuron.number]
        sensed = sum(1 for s in links if s.link_type != "neuron")
        forward = sum(
            1 for s in links if s.link_type == "neuron" and layer[s.from_neuron] < neuron.layer
        )  # a link from a neuron of the same or a later layer reads the last cycle
        back = sum(1 for s in links if s.link_type == "neuron") - forward
        shapes[(neuron.activation, neuron.learning, sensed, forward, back)] += 1
    return repr(sorted(shapes.items()))


FINGERPRINTS = {
    "neurons": lambda g: str(len(g.neurons)),
    "ours": fingerprint_of,
    "topology": lambda g: fingerprint_of(g) + " " + neuron_shapes(g),
}


def final_sets(store: Store) -> dict[tuple[str, int, str], list[dict[str, int]]]:
    """(scape, population size, sensors) -> per finished run and species, the counts."""
    found: dict[tuple[str, int, str], list[dict[str, int]]] = defaultdict(list)
    with store.read() as session:
        runs = session.scalars(
            select(Population).where(
                Population.scape.like("flatland-%"), Population.stage == "done"
            )
        ).all()
        for run in runs:
            config = from_stored(run.scape, run.config)
            sensors = config.scape.get("sensors", "range+color")
            in_pool = select(PoolEntry.agent_id).where(
                PoolEntry.population_id == run.id, PoolEntry.left_at.is_(None)
            )
            members = session.execute(
                select(Agent.id, Agent.species).where(
                    Agent.population_id == run.id,
                    or_(Agent.status == "alive", Agent.id.in_(in_pool)),
                )
            ).all()
            by_species: dict[str, list] = defaultdict(list)
            for agent_id, species in members:
                by_species[species].append(load_genotype(session, agent_id))
            for species, genotypes in by_species.items():
                counts = {name: len({f(g) for g in genotypes}) for name, f in FINGERPRINTS.items()}
                counts["size"] = len(genotypes)
                found[(f"{run.scape} {species}", config.population_size, sensors)].append(counts)
    return found


def spread(values: list[int]) -> str:
    return f"{statistics.fmean(values):.1f} ({min(values)}-{max(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", required=True, help="a database holding finished Flatland runs")
    args = parser.parse_args()
    found = final_sets(Store(args.db))
    names = ("size", *FINGERPRINTS)
    header = f"{'scape, species':<26} {'P':>3} {'sensors':<12} {'runs':>4} " + " ".join(
        f"{name:>15}" for name in names
    )
    print("Distinct agents of the final Total Population Set, mean (min-max) over runs\n")
    print(header + f" {'paper':>7}")
    print("-" * (len(header) + 8))
    for (scape, size, sensors), runs in sorted(found.items()):
        cells = " ".join(f"{spread([r[name] for r in runs]):>15}" for name in names)
        print(f"{scape:<26} {size:>3} {sensors:<12} {len(runs):>4} {cells} {PAPER[size]:>7}")


if __name__ == "__main__":
    main()
