"""The same seed and controllers give the same trajectory in a fresh process."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import hashlib, json
    import numpy as np
    from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
    from dxnn_db.runtime.phenotype import compile_genotype
    from dxnn_db.sims.flatland.config import FlatlandConfig
    from dxnn_db.sims.flatland.policies import forager, hunter
    from dxnn_db.sims.flatland.world import World

    def net(rng):
        synapses = tuple(
            SynapseGene(2 * n + s, n, "block", tuple(rng.uniform(-1.5, 1.5, 5)), from_sensor=s)
            for n in range(2) for s in range(2)
        ) + (SynapseGene(4, 0, "neuron", (0.7,), from_neuron=1),)
        return compile_genotype(Genotype(
            "det", "neural", 0, (SensorGene(0, "range", 5), SensorGene(1, "color", 5)),
            (ActuatorGene(0, "two_wheels", 2, (0, 1)),),
            tuple(NeuronGene(n, 0.0, "tanh", "none", 0) for n in range(2)), synapses,
        )).net

    config = FlatlandConfig(poison=10)
    world = World(config, seed=2024)
    rng = np.random.default_rng(5)
    serials = {"prey": 0, "predator": 0}
    def enter(species):
        policy = net(rng) if serials[species] % 2 == 0 else (
            forager(config) if species == "prey" else hunter(config))
        world.add_robot(species, serials[species], policy)
        serials[species] += 1
    for _ in range(8):
        enter("prey")
    for _ in range(3):
        enter("predator")
    digest = hashlib.sha256()
    for _ in range(1500):
        report = world.step()
        for life in report.deaths:
            enter(life.species)
        digest.update(repr(report).encode())
    digest.update(json.dumps(world.state(), sort_keys=True).encode())
    print(digest.hexdigest(), sum(serials.values()))
    """
)


def run_fresh() -> str:
    result = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300, check=True
    )
    return result.stdout.strip()


def run_here() -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(SCRIPT, "<determinism>", "exec"), {})
    return out.getvalue().strip()


def test_the_same_seed_gives_the_same_trajectory_in_fresh_processes():
    first, second = run_fresh(), run_fresh()
    assert first == second
    assert int(first.split()[1]) > 11  # robots died and were replaced along the way
    assert run_here() == first  # and in this process too
