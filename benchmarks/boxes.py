"""One boxes evaluation at 11×11 (75 trials), with and without the substrate decode that precedes
it in a run, against the 1 ms target (issue 25; docs/boxes.md).

    python benchmarks/boxes.py [--repeats 200]

The agent is the hand-made closeness CPPN of tests/sims/boxes_cppn.py (3 neurons, depth 0,
Gauci's mapping: 14,641 links). Medians of --repeats calls, measured side by side in one run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "sims"))

from boxes_cppn import closeness_genotype  # noqa: E402
from timing import median_seconds  # noqa: E402

from dxnn_db.runtime.phenotype import compile_genotype  # noqa: E402
from dxnn_db.sims.registry import make_scape  # noqa: E402

TARGET_MS = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    phenotype = compile_genotype(closeness_genotype())
    scape = make_scape("boxes")
    net, params = phenotype.agent_net, phenotype.net.params
    rows = [
        ("75 trials of a decoded substrate", lambda: scape.evaluate(net, 0)),
        ("decode (CPPN over 14,641 pairs)", lambda: phenotype.with_params(params)),
        (
            "decode + 75 trials (one evaluation)",
            lambda: scape.evaluate(phenotype.with_params(params), 0),
        ),
    ]
    print(f"{'boxes at 11×11':40} {'median ms':>10} {'target ms':>10}")
    for label, call in rows:
        target = f"{TARGET_MS:.1f}" if label.startswith("decode +") else "-"
        print(f"{label:40} {median_seconds(call, args.repeats) * 1e3:10.3f} {target:>10}")


if __name__ == "__main__":
    main()
