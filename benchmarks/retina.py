"""One retina evaluation (256 retinas) for each method of `dxnn bench retina`, beside the spec's
reference figure (TEA's Gymnasium loop: 1.3 ms for the 256; target "well under 1 ms" for DXNN)
and the champion's modularity measure (docs/retina.md).

    python benchmarks/retina.py [--repeats 200]

The agents are seed agents of the bench's settings (seed 1): a substrate core (depth 1, 4×4
plane, 176 links; its CPPN decoded anew each evaluation, as in a run), a neural core, and a
random abrain genome mutated 30 times (`ANN3D.build` + 256 steps) when abrain is installed.
Medians of --repeats calls, measured side by side in one run.
"""

from __future__ import annotations

import argparse

from timing import median_seconds

from dxnn_db.analysis.modularity import retina_modularity
from dxnn_db.cli.retina_bench import method_config
from dxnn_db.evolution.initialize import seed_genotype
from dxnn_db.rng import Purpose, generator
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims.registry import make_scape, scape_spec

REFERENCE_MS = 1.3  # TEA's 256 retinas (spec "Retina", Cost)
TARGET_MS = 1.0


def seed_phenotype(method: str):
    config = method_config(method, (), 10_000)
    genotype = seed_genotype(
        scape_spec("retina"), config, generator(1, 0, 0, Purpose.SEED_AGENT), "bench/0", 0
    )
    return compile_genotype(genotype, config.weight_clamp)


def abrain_call():
    try:
        import abrain
    except ImportError:
        return None
    from dxnn_db.sims import retina, retina_abrain

    data = abrain.Genome.Data.create_for_eshn_cppn(dimension=3, seed=1)
    genome = abrain.Genome.random(data)
    for _ in range(30):
        genome.mutate(data)
    inputs, outputs = retina_abrain._points(abrain)
    pixels, targets = retina.retinas()

    def call():
        ann = abrain.ANN3D.build(inputs, outputs, genome)
        retina_abrain.errors(ann, pixels, targets)

    return call


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    scape = make_scape("retina")
    substrate = seed_phenotype("substrate")
    params = substrate.net.params
    neural = seed_phenotype("neural").agent_net
    rows = [
        ("substrate: 256 retinas", lambda: scape.evaluate(substrate.agent_net, 0), False),
        (
            "substrate: decode + 256 (one evaluation)",
            lambda: scape.evaluate(substrate.with_params(params), 0),
            True,
        ),
        ("neural seed: 256 retinas", lambda: scape.evaluate(neural, 0), True),
        ("modularity Q of the substrate", lambda: retina_modularity(substrate.agent_net), False),
    ]
    peer = abrain_call()
    if peer is not None:
        rows.append(("abrain: build + 256 retinas", peer, False))
    print(f"{'retina (256 retinas)':42} {'median ms':>10} {'target ms':>10} {'TEA ms':>8}")
    for label, call, evaluation in rows:
        target = f"<{TARGET_MS:.1f}" if evaluation else "-"
        reference = f"{REFERENCE_MS:.1f}" if evaluation or label.startswith("abrain") else "-"
        ms = median_seconds(call, args.repeats) * 1e3
        print(f"{label:42} {ms:10.3f} {target:>10} {reference:>8}")


if __name__ == "__main__":
    main()
