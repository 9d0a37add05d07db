"""The published figures our benchmarks print beside ours, as the DXNN paper gives them
(../shared/paper/dxnn-paper.txt, §5.3–§7; its Tables 1 and 2 copy Gomez et al. 2008).

Table 1 is keyed by the scape registry's `paper` label, so a scape that reproduces a table says
so in its spec (sims/registry.py). The paper writes CMA-ES as "CMA-EX" in Table 1.
"""

from __future__ import annotations

# paper label -> [(method, mean evaluations)], in the paper's order; None: the paper has no value.
DOUBLE_POLE: dict[str, list[tuple[str, int | None]]] = {
    "Table 1": [
        ("RWG", 474_329),
        ("EP", 307_200),
        ("CNE", 22_100),
        ("SANE", 12_600),
        ("Q-MLP", 10_582),
        ("NEAT", 3_600),
        ("ESP", 3_800),
        ("CoSyNE", 954),
        ("CMA-ES", 895),
        ("DXNN (paper)", 725),
    ],
    "Table 2 (standard fitness)": [
        ("RWG", 415_209),
        ("SANE", 262_700),
        ("CNE", 76_906),
        ("ESP", 7_374),
        ("NEAT", None),
        ("CMA-ES", 3_521),
        ("CoSyNE", 1_249),
        ("DXNN (paper)", 2_359),
    ],
    "Table 2 (damped fitness)": [
        ("RWG", 1_232_296),
        ("SANE", 451_612),
        ("CNE", 87_623),
        ("ESP", 26_342),
        ("NEAT", 6_929),
        ("CMA-ES", 6_061),
        ("CoSyNE", 3_416),
        ("DXNN (paper)", 2_313),
    ],
}
# The paper's neuron counts of DXNN's solutions (§5.3, §5.4; XOR: §5.2).
DXNN_NEURONS = {
    "Table 1": "1-2",
    "Table 2 (standard fitness)": "2-3",
    "Table 2 (damped fitness)": "2-3",
}
XOR_NEURONS = "2-3"
# What the peers generalised to (of 625 starts), as Gomez et al. report it.
PEER_GENERALIZATION = "236-300"

# Tables 3-5 (§7, DPB with damping, population 10 unless the row says otherwise): the settings
# `dxnn bench ablation` runs, in the paper's order -> (mean evaluations, mean neurons, share of
# failed runs).
ABLATION: dict[str, dict[tuple[tuple[str, float], ...], tuple[int, float, float]]] = {
    "bmm": {  # Table 3
        (("base_max_mistakes", 1),): (1596, 8.5, 0.46),
        (("base_max_mistakes", 5),): (1545, 4.7, 0.10),
        (("base_max_mistakes", 10),): (2084, 3.59, 0.0),
        (("base_max_mistakes", 20),): (2313, 2.74, 0.0),
        (("base_max_mistakes", 30),): (2803, 2.73, 0.0),
        (("base_max_mistakes", 50),): (2951, 2.62, 0.0),
        (("base_max_mistakes", 100),): (3919, 2.44, 0.0),
    },
    "popsize": {  # Table 4
        (("population_size", 5), ("base_max_mistakes", 10)): (1968, 3.74, 0.04),
        (("population_size", 10), ("base_max_mistakes", 10)): (2084, 3.59, 0.0),
        (("population_size", 20), ("base_max_mistakes", 10)): (2214, 3.1, 0.0),
        (("population_size", 30), ("base_max_mistakes", 10)): (2274, 2.79, 0.0),
        (("population_size", 50), ("base_max_mistakes", 10)): (2953, 2.61, 0.0),
        (("population_size", 100), ("base_max_mistakes", 10)): (4576, 2.38, 0.0),
        (("population_size", 5), ("base_max_mistakes", 50)): (4215, 2.76, 0.0),
        (("population_size", 10), ("base_max_mistakes", 50)): (2951, 2.62, 0.0),
        (("population_size", 20), ("base_max_mistakes", 50)): (4526, 2.34, 0.0),
        (("population_size", 30), ("base_max_mistakes", 50)): (5805, 2.35, 0.0),
        (("population_size", 50), ("base_max_mistakes", 50)): (7538, 2.29, 0.0),
        (("population_size", 100), ("base_max_mistakes", 50)): (11881, 2.13, 0.0),
    },
    "rim": {  # Table 5, BaseMaxMistakes 50: the label ±L is weight_limit = L
        (("weight_limit", 3.141592653589793), ("base_max_mistakes", 50)): (2951, 2.62, 0.0),
        (("weight_limit", 1.5707963267948966), ("base_max_mistakes", 50)): (3880, 2.66, 0.0),
        (("weight_limit", 1.0), ("base_max_mistakes", 50)): (4106, 2.68, 0.0),
        (("weight_limit", 0.5), ("base_max_mistakes", 50)): (5135, 2.92, 0.0),
        (("weight_limit", 0.3), ("base_max_mistakes", 50)): (14594, 5.94, 0.22),
        (("weight_limit", 0.2), ("base_max_mistakes", 50)): (25038, 11.76, 0.56),
    },
}


def double_pole_rows(table: str) -> list[tuple[str, int | None]]:
    return DOUBLE_POLE[table]


def study_settings(study: str) -> list[dict]:
    """The configuration overrides of each row of one of the paper's Tables 3-5."""
    return [dict(setting) for setting in ABLATION[study]]
