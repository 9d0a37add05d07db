"""The names a configuration or a genotype may use, known without importing what implements them.

Validating a configuration, checking a genotype file or printing `dxnn --help` must not pull in
numba or the tuning code, so the tags live here as plain data. runtime/activations.py,
runtime/learning.py and evolution/tuning/ register their implementations against these lists (a
tag missing here cannot be registered), and tests/test_catalog.py checks both sides agree.
"""

from __future__ import annotations

import importlib.util

# The least weight_clamp a run or a genotype file may give (smaller clamps every weight to ~0).
MIN_WEIGHT_CLAMP = 1e-6

# Activation functions (spec §1, docs/network.md), in the order of their integer codes.
ACTIVATIONS: tuple[str, ...] = (
    "tanh",
    "sigmoid",
    "sin",
    "cos",
    "gaussian",
    "linear",
    "absolute",
    "sqrt",
    "log",
    "sgn",
    "bin",
    "trinary",
    "multiquadric",
    "quadratic",
    "mexican_hat",
)

# Learning methods and how many learning parameters a neuron using one carries (spec §1), in the
# order of their codes: "none" must stay first (code 0 means "does not learn" to the kernels).
LEARNING_PARAMETERS: dict[str, int] = {"none": 0, "hebbian": 1, "oja": 1, "neuromodulation": 5}
LEARNING: tuple[str, ...] = tuple(LEARNING_PARAMETERS)

# Tuning strategies (evolution/tuning/), with the module and the extra a strategy needs.
TUNING_STRATEGIES: dict[str, tuple[str, str] | None] = {"rim": None, "cmaes": ("cma", "cmaes")}


# Substrate cores (docs/substrate.md; spec substrate.md §2–§5): the link forms and plasticity
# modes a substrate may have, its CPPs (what the CPPN reads of a (pre, post) pair of neurodes:
# vector length as a function of the substrate's dimensions D, or None where it does not exist)
# and its CEPs (what the CPPN's outputs become: vector length).
CORE_TYPES: tuple[str, ...] = ("neural", "substrate")
SUBSTRATE_LINK_FORMS: tuple[str, ...] = (
    "l2l_feedforward",  # each processing layer reads the previous layer
    "jordan_recurrent",  # the first processing layer also reads last step's output layer
    "neuronself_recurrent",  # each processing neurode also reads its own last output
)
SUBSTRATE_PLASTICITY: tuple[str, ...] = (
    "none",  # weights decoded once per evaluation
    "iterative",  # weights start at 0; every step each link's CPPN query gives its change
    "abcn",  # decoded once with a learning rule per link: W += N(A·I·O + B·I + C·O)
)
PLASTIC_SUBSTRATES: tuple[str, ...] = ("iterative", "abcn")
CPPS: dict[str, object] = {
    "cartesian": lambda d: 2 * d,  # P ++ Q
    "centripetal_distances": lambda d: 2,  # [|P|, |Q|] (DXNN2: centripital_distances)
    "cartesian_distance": lambda d: 1,  # [|Q - P|]
    "cartesian_coord_diffs": lambda d: d,  # Q - P (DXNN2: cartesian_CoordDiffs)
    "cartesian_gaussed_coord_diffs": lambda d: d,  # exp(-(q - p)^2) (cartesian_GaussedCoordDiffs)
    "spherical": lambda d: 6 if d == 3 else None,  # [rho, theta, phi] of each endpoint
    # [I, O, W]: the link's presynaptic and postsynaptic outputs and its weight, only for a
    # plastic substrate (DXNN2 prefixes every CPP's vector with them; here they are one CPP).
    "iow": lambda d: 3,
}
# CPPs only a plastic substrate's CPPN may read.
PLASTIC_CPPS: tuple[str, ...] = ("iow",)
CEPS: dict[str, int] = {
    "set_weight": 1,  # o -> w (threshold, scale, saturation)
    "weight_expression": 2,  # [W, E]: w from W where E > 0, else no link (LEO)
    "delta_weight": 1,  # o -> the weight's change this step (iterative)
    "set_abcn": 5,  # [W, A, B, C, N]: the weight and its learning rule (abcn)
}
# The CEPs a substrate of each plasticity may have (a substrate core has exactly one, so
# DXNN2's add_cep never finds one to add).
CEPS_OF_PLASTICITY: dict[str, tuple[str, ...]] = {
    "none": ("set_weight", "weight_expression"),
    "iterative": ("delta_weight",),
    "abcn": ("set_abcn",),
}
# Link expression (LEO, Verbancsics & Stanley 2011) of a plasticity-none substrate's seed:
# off (set_weight), on (weight_expression, its E output as random as W), or on with E seeded
# toward local links (a Gaussian of the coordinate differences).
LINK_EXPRESSION: tuple[str, ...] = ("none", "leo", "leo_local")


def cpp_vector_length(cpp: str, dimensions: int) -> int | None:
    """How many values a CPP gives the CPPN on a substrate of `dimensions`, None where the CPP
    does not exist (an unknown tag, or spherical coordinates outside three dimensions)."""
    rule = CPPS.get(cpp)
    return None if rule is None else rule(dimensions)  # type: ignore[operator]


def parameter_count(learning: str) -> int:
    """Learning parameters a neuron with this method carries (eta; eta A B C D …)."""
    return LEARNING_PARAMETERS[learning]


def modulated(learning: str) -> bool:
    """Whether synapses into a neuron with this method may be modulatory."""
    return learning == "neuromodulation"


def missing_extra(strategy: str) -> str | None:
    """The install hint when a strategy's package is absent, else None (nothing is imported)."""
    needs = TUNING_STRATEGIES.get(strategy)
    if needs is None or importlib.util.find_spec(needs[0]) is not None:
        return None
    module, extra = needs
    return f"tuning = {strategy!r} needs the {module} package: pip install 'dxnn_db[{extra}]'"
