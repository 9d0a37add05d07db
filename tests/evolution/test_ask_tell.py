"""Tuners ask and tell one evaluation at a time and checkpoint to JSON: a rebuilt tuner makes
the same asks as the original; and the generational path's results are pinned, so a change of
any random stream fails here loudly.

What is pinned is what docs/network.md promises: RIM's parameters to the last bit (elementwise
numpy, no BLAS); CMA-ES's counts exactly and its parameters and fitness to 1e-9 relative, since
cma's covariance arithmetic goes through BLAS and OpenBLAS picks its kernel per CPU (the last
bits differ between e.g. the Haswell and SkylakeX kernels). The pins are checked under several
`OPENBLAS_CORETYPE` kernels in subprocesses (`test_cmaes_pins_hold_under_every_blas_kernel`)."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from genotype_strategies import genotypes
from hypothesis import given
from hypothesis import strategies as st

import dxnn_db.evolution.tuning as tuning
from dxnn_db.config import Config, resolve
from dxnn_db.evolution.tuning import Episodes, Tuner, TuningJob, TuningProblem, restore, start
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.rng import Purpose, generator
from dxnn_db.runtime.kernels import new_state, step
from dxnn_db.runtime.phenotype import Phenotype, compile_genotype
from dxnn_db.sims.base import Evaluation, Scape
from dxnn_db.sims.registry import make_scape

# --- hand-made networks -------------------------------------------------------------------------


def xor_genotype() -> Genotype:
    """Three neurons of generations 1, 1, 0 (tanh, sin, tanh with Hebbian learning), biases and
    links: 9 parameters."""
    neurons = (
        NeuronGene(0, 0.5, "tanh", "none", 1, 0.2),
        NeuronGene(1, 0.0, "sin", "none", 1),
        NeuronGene(2, 0.0, "tanh", "hebbian", 0, -0.1, (0.05,)),
    )
    synapses = (
        SynapseGene(0, 1, "block", (0.3, -0.4), from_sensor=0),
        SynapseGene(1, 2, "block", (-0.7, 0.5), from_sensor=0),
        SynapseGene(2, 0, "neuron", (0.9,), from_neuron=1),
        SynapseGene(3, 0, "neuron", (-1.1,), from_neuron=2),
    )
    return Genotype(
        "t/0",
        "neural",
        1,
        (SensorGene(0, "s", 2),),
        (ActuatorGene(0, "a", 1, (0,)),),
        neurons,
        synapses,
    )


def pole_genotype(inputs: int, neurons: int) -> Genotype:
    """`neurons` tanh neurons of generations 0, 1, … reading the whole pole state; the first
    drives the cart, the others feed it."""
    genes = tuple(NeuronGene(i, 0.0 if i else 0.5, "tanh", "none", i) for i in range(neurons))
    weights = [tuple(0.1 * (i + 1) * (-1) ** k for k in range(inputs)) for i in range(neurons)]
    synapses = [SynapseGene(i, i, "block", weights[i], from_sensor=0) for i in range(neurons)]
    synapses += [
        SynapseGene(neurons + i - 1, 0, "neuron", (0.5,), from_neuron=i) for i in range(1, neurons)
    ]
    return Genotype(
        "t/0",
        "neural",
        neurons - 1,
        (SensorGene(0, "pole_state", inputs),),
        (ActuatorGene(0, "cart_force", 1, (0,)),),
        genes,
        tuple(synapses),
    )


def one_weight_genotype() -> Genotype:
    """One neuron, one weight: CMA-ES pads it to two dimensions."""
    return Genotype(
        "t/0",
        "neural",
        0,
        (SensorGene(0, "x", 1),),
        (ActuatorGene(0, "y", 1, (0,)),),
        (NeuronGene(0, 0.0, "tanh", "none", 0),),
        (SynapseGene(0, 0, "block", (0.2,), from_sensor=0),),
    )


class OneInput(Scape):
    """Fit y = tanh(0.7 x) at four points."""

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        error = 0.0
        for x in (-1.0, -0.5, 0.5, 1.0):
            state, out = new_state(net), np.zeros(1)
            step(net, state.buf, state.w, np.array([x]), out)
            error += (out[0] - math.tanh(0.7 * x)) ** 2
        return Evaluation(float(1.0 / (error + 1e-3)))


# --- the generational path, pinned --------------------------------------------------------------

# name: (scape, genotype, --set options, serial, budget); seed 7, generation 3.
JOBS = {
    "xor-rim": ("xor", xor_genotype, ["tuning=rim"], 0, 10_000),
    "xor-rim-dxnn2": ("xor", xor_genotype, ["tuning=rim", "perturbation=dxnn2"], 1, 10_000),
    "xor-cmaes": ("xor", xor_genotype, ["tuning=cmaes"], 2, 10_000),
    "dpb-v-cmaes-goal": (
        "dpb-v",
        lambda: pole_genotype(6, 1),
        ["tuning=cmaes", "base_max_mistakes=1000", "cmaes_sigma=2.0"],
        0,
        3_000,
    ),
    "dpb-nv-rim-budget": ("dpb-nv", lambda: pole_genotype(3, 2), ["tuning=rim"], 3, 15),
    # The xor configuration; the scape is OneInput (see `patched`).
    "one-weight-cmaes": (
        "xor",
        one_weight_genotype,
        ["tuning=cmaes", "base_max_mistakes=30"],
        4,
        10_000,
    ),
}

# name: (params, (fitness, evaluations, goal_evaluation, best_evaluation, max_mistakes)), as
# the tuning phase computed them before it became ask/tell (and must forever, for stored runs).
PINNED = {
    "xor-rim": (
        "0.6921503598531182 -0.7731798078905644 -2.513411307182192 1.0555353789913475"
        " 1.1239044950594028 1.3817519883541216 -2.8876584227613815 0.4596953525172372 0.05",
        (0.6334945131629334, 64, None, 52, 13),
    ),
    "xor-rim-dxnn2": (
        "1.5216986774609789 -1.2612036691992672 -2.602510677118646 3.334659084632302"
        " -1.5790122394679065 -1.252383080972963 3.961971817702355 0.8408088713813171"
        " 1.8316649483073182",
        (0.5404874420982941, 42, None, 30, 13),
    ),
    "xor-cmaes": (
        "0.5895156115442036 -1.7587277644222765 0.8950474867570046 0.36629961278497924"
        " -0.5049103712269706 -0.13432635394085635 -0.861979401960802 -0.7368233090516607"
        " -0.7302794131749966",
        (0.18989239883592157, 14, None, 2, 13),
    ),
    "dpb-v-cmaes-goal": (
        "-0.9450828522838396 -0.9789392438278659 -6.688157876885461 -3.7528723572300544"
        " 3.444342426411029 3.3414451902078834",
        (100000.0, 258, 258, 258, 1002),
    ),
    "dpb-nv-rim-budget": (
        "0.2 1.095740311384253 -0.9770615177840465 0.1 0.5333339770103042 0.1 -1.0924782086140534",
        (57.0, 15, None, 12, 23),
    ),
    "one-weight-cmaes": (
        "0.7000890348752092",
        (999.990495818698, 97, None, 67, 31),
    ),
}


def job(name: str) -> TuningJob:
    scape, genotype, sets, serial, budget = JOBS[name]
    return TuningJob(
        serial=serial,
        generation=3,
        seed=7,
        phenotype=compile_genotype(genotype()),
        scape=scape,
        scape_options={},
        config=resolve(scape, sets=sets),
        budget=budget,
    )


def scape_of(name: str, the_job: TuningJob) -> Scape:
    return OneInput() if name == "one-weight-cmaes" else make_scape(the_job.scape, {})


@pytest.mark.parametrize("name", list(JOBS))
def test_the_generational_results_are_pinned(monkeypatch, name):
    the_job = job(name)
    monkeypatch.setattr(tuning, "_scape", lambda scape, options: scape_of(name, the_job))
    result = tuning.run(the_job)
    got = (
        result.params.tolist(),
        result.fitness,
        result.evaluations,
        result.goal_evaluation,
        result.best_evaluation,
        result.max_mistakes,
    )
    assert_as_pinned(name, got)


def pinned(name: str) -> tuple:
    params, rest = PINNED[name]
    return ([float(word) for word in params.split()], *rest)


# CMA-ES's floats may differ in the last bits between BLAS kernels (observed: up to 5e-13
# absolute on parameters of size 1-7); this is the promise of docs/network.md, with a margin.
BLAS_RELATIVE = 1e-9


def blas_dependent(name: str) -> bool:
    return "tuning=cmaes" in JOBS[name][2]


def assert_as_pinned(name: str, got: tuple) -> None:
    """`got` (params, fitness, counts …) is the pinned result: bit for bit where no BLAS is
    involved; for CMA-ES the counts exactly and the floats to BLAS_RELATIVE."""
    expected = pinned(name)
    if not blas_dependent(name):
        assert got == expected
        return
    (params, fitness, *counts), (want_params, want_fitness, *want_counts) = got, expected
    assert counts == want_counts
    assert fitness == pytest.approx(want_fitness, rel=BLAS_RELATIVE, abs=0)
    assert params == pytest.approx(want_params, rel=BLAS_RELATIVE, abs=1e-12)


def resumed_run(name: str, every: int) -> tuple:
    """tuning.run's phase, but the tuner goes through JSON text and is rebuilt every `every`
    evaluations (alternately before an ask and between an ask and its tell)."""
    the_job = job(name)
    problem = TuningProblem.of(the_job.phenotype, the_job.config, the_job.budget)
    seed = generator(the_job.seed, the_job.generation, the_job.serial, Purpose.EPISODE)
    episodes = Episodes(the_job.phenotype, scape_of(name, the_job), int(seed.integers(2**63 - 1)))
    rng = generator(the_job.seed, the_job.generation, the_job.serial, Purpose.TUNING)
    tuner = start(problem, rng)
    while not tuner.done:
        cut = tuner.evaluations % every == 0
        if cut and tuner.evaluations % (2 * every) == 0:
            tuner = through_json(problem, tuner)
        params = tuner.ask()
        if cut and tuner.evaluations % (2 * every) != 0:
            tuner = through_json(problem, tuner)
            np.testing.assert_array_equal(tuner.ask(), params)  # the pending ask survives
        tuner.tell(*episodes.evaluate(params, tuner.best_fitness))
    return (
        tuner.best_params.tolist(),
        tuner.best_fitness,
        tuner.evaluations,
        tuner.goal_evaluation,
        tuner.best_evaluation,
        problem.max_mistakes,
    )


@pytest.mark.parametrize("name", list(JOBS))
def test_a_phase_rebuilt_from_checkpoints_ends_as_the_generational_one(name):
    assert_as_pinned(name, resumed_run(name, every=5))


# --- the pins under several BLAS kernels --------------------------------------------------------

# OpenBLAS kernels (OPENBLAS_CORETYPE) and the CPU flags each needs.
KERNELS = {
    "Sandybridge": {"avx"},
    "Haswell": {"avx2", "fma"},
    "SkylakeX": {"avx512f", "avx512bw", "avx512vl", "avx512dq"},
}

_UNDER_KERNEL = """
import ctypes, glob, json, os, sys
import numpy
sys.path[:0] = sys.argv[1:3]
import test_ask_tell as t
import dxnn_db.evolution.tuning as tuning

here = os.path.dirname(numpy.__file__)
libs = glob.glob(os.path.join(here, os.pardir, "numpy.libs", "*openblas*"))
corename = ctypes.CDLL(libs[0]).gotoblas_corename
corename.restype = ctypes.c_char_p
results = {}
for name in [n for n in t.JOBS if t.blas_dependent(n)]:
    job = t.job(name)
    tuning._scape = lambda scape, options, name=name, job=job: t.scape_of(name, job)
    r = tuning.run(job)
    results[name] = [r.params.tolist(), r.fitness, r.evaluations, r.goal_evaluation,
                     r.best_evaluation, r.max_mistakes]
print(json.dumps({"kernel": corename().decode(), "results": results}))
"""


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    return set(line.partition(":")[2].split())


def _numpy_openblas() -> bool:
    libs = Path(np.__file__).parent.parent / "numpy.libs"
    return any("openblas" in p.name for p in libs.glob("*")) if libs.is_dir() else False


def test_cmaes_pins_hold_under_every_blas_kernel():
    """Each kernel this CPU can run (at least two) gives the pinned CMA-ES results within the
    promise; the kernel really is the one asked for (OpenBLAS reports it)."""
    if platform.machine() not in ("x86_64", "AMD64") or not _numpy_openblas():
        pytest.skip("OPENBLAS_CORETYPE names x86-64 kernels of numpy's bundled OpenBLAS")
    flags = _cpu_flags()
    kernels = [kernel for kernel, needs in KERNELS.items() if needs <= flags]
    assert len(kernels) >= 2, f"this x86-64 CPU runs fewer than two of {list(KERNELS)}"
    here = Path(__file__).resolve().parent
    for kernel in kernels:
        env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
        done = subprocess.run(
            [sys.executable, "-c", _UNDER_KERNEL, str(here), str(here.parent)],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        report = json.loads(done.stdout.splitlines()[-1])
        assert report["kernel"] == kernel
        for name, got in report["results"].items():
            assert_as_pinned(name, tuple(got))


# --- checkpoints of random tuners ---------------------------------------------------------------


def through_json(
    problem: TuningProblem, tuner: Tuner, checkpoints: list[dict] | None = None
) -> Tuner:
    """The tuner rebuilt from its checkpoint as the database would keep it: strict JSON text."""
    state = json.loads(json.dumps(tuner.state(), allow_nan=False))
    if checkpoints is not None:
        checkpoints.append(state)
    return restore(problem, state)


@dataclass(frozen=True)
class Landscape:
    """A deterministic fitness of the parameters; `step` > 0 makes it flat in places (CMA-ES
    then stops by its own criteria and restarts); the goal is fitness >= `goal`."""

    centre: float
    step: float
    goal: float

    def __call__(self, params: np.ndarray) -> tuple[float, bool]:
        fitness = -float(np.sum(np.sin(params + self.centre) ** 2 + 0.1 * params**2))
        if self.step:
            fitness = self.step * math.floor(fitness / self.step)
        return fitness, fitness >= self.goal


def summary(tuner: Tuner) -> tuple:
    return (
        tuner.best_params.tolist(),
        tuner.best_fitness,
        tuner.evaluations,
        tuner.goal_evaluation,
        tuner.best_evaluation,
        tuner.done,
    )


def drive(
    problem: TuningProblem,
    seed: int,
    landscape: Landscape,
    cuts: dict[int, bool],
    checkpoints: list[dict] | None = None,
) -> tuple[list[list[float]], tuple]:
    """Every ask and the final bookkeeping of a phase; at evaluation k of `cuts` the tuner is
    rebuilt from JSON (collected in `checkpoints`), between the ask and its tell when cuts[k]."""
    tuner = start(problem, np.random.default_rng(seed))
    asks = []
    while not tuner.done:
        mid_ask = cuts.get(tuner.evaluations)
        if mid_ask is False:
            tuner = through_json(problem, tuner, checkpoints)
        params = tuner.ask()
        if mid_ask:
            tuner = through_json(problem, tuner, checkpoints)
        asks.append(params.tolist())
        tuner.tell(*landscape(params))
    return asks, summary(tuner)


@st.composite
def phases(draw):
    genotype = draw(genotypes(max_neurons=4))
    tuning_name = draw(st.sampled_from(["rim", "cmaes"]))
    config = Config(
        tuning=tuning_name,
        perturbation=draw(st.sampled_from(["paper", "dxnn2"])),
        base_max_mistakes=draw(st.integers(1, 15)),
        cmaes_popsize=draw(st.sampled_from([0, 3, 6])),
        cmaes_sigma=draw(st.sampled_from([0.3, 1.0])),
        weight_clamp=draw(st.sampled_from([1.0, 10 * math.pi])),
    )
    # Stored weights may lie beyond weight_clamp (clamping applies after perturbations).
    problem = TuningProblem.of(compile_genotype(genotype), config, draw(st.integers(1, 120)))
    landscape = Landscape(
        centre=draw(st.floats(-2, 2)),
        step=draw(st.sampled_from([0.0, 0.0, 0.5, 5.0])),
        goal=draw(st.sampled_from([math.inf, -0.05])),
    )
    cuts = draw(st.dictionaries(st.integers(0, 120), st.booleans(), max_size=4))
    return problem, draw(st.integers(0, 2**32)), landscape, cuts


@given(phases())
def test_a_tuner_rebuilt_from_its_checkpoints_asks_what_the_original_asks(phase):
    problem, seed, landscape, cuts = phase
    assert drive(problem, seed, landscape, cuts) == drive(problem, seed, landscape, {})


@pytest.mark.parametrize("strategy", ["rim", "cmaes"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_tuner_rebuilt_at_every_step_asks_what_the_original_asks(strategy, seed):
    phenotype = compile_genotype(xor_genotype())
    config = Config(tuning=strategy, base_max_mistakes=100, cmaes_popsize=3)
    problem = TuningProblem.of(phenotype, config, 150)
    # Flat in large parts, with a small population: CMA-ES stops on its own and restarts.
    landscape = Landscape(centre=0.3 * seed, step=5.0, goal=math.inf)
    every = {k: k % 2 == 1 for k in range(150)}
    checkpoints: list[dict] = []
    assert drive(problem, seed, landscape, every, checkpoints) == drive(
        problem, seed, landscape, {}
    )
    assert len(checkpoints) == checkpoints[-1]["evaluations"] + 1
    if strategy == "cmaes":
        runs = {json.dumps(c["search"]["run"]["rng"]) for c in checkpoints if c["search"]["run"]}
        assert len(runs) > 1


def test_a_cmaes_checkpoint_of_a_one_weight_network_replays_the_padding():
    problem = TuningProblem.of(compile_genotype(one_weight_genotype()), Config(tuning="cmaes"), 60)
    landscape = Landscape(centre=1.0, step=0.0, goal=math.inf)
    cuts = {k: k % 3 == 0 for k in range(0, 60, 4)}
    assert drive(problem, 5, landscape, cuts) == drive(problem, 5, landscape, {})


# --- the protocol -------------------------------------------------------------------------------


def xor_problem(strategy: str = "rim", budget: int = 100, **config) -> TuningProblem:
    return TuningProblem.of(
        compile_genotype(xor_genotype()), Config(tuning=strategy, **config), budget
    )


@pytest.mark.parametrize("strategy", ["rim", "cmaes"])
def test_the_first_ask_is_the_stored_parameters_and_asking_again_repeats(strategy):
    problem = xor_problem(strategy)
    tuner = start(problem, np.random.default_rng(0))
    first = tuner.ask()
    np.testing.assert_array_equal(first, problem.params)
    first[0] = 99.0  # the caller's copy
    np.testing.assert_array_equal(tuner.ask(), problem.params)
    tuner.tell(1.0)
    second = tuner.ask()
    np.testing.assert_array_equal(tuner.ask(), second)
    assert not np.array_equal(second, problem.params)
    assert tuner.evaluations == 1


def test_tell_needs_an_ask_and_ask_ends_with_the_phase():
    tuner = start(xor_problem(budget=2), np.random.default_rng(0))
    with pytest.raises(RuntimeError):
        tuner.tell(1.0)
    for _ in range(2):
        tuner.ask()
        tuner.tell(1.0)
    assert tuner.done
    with pytest.raises(RuntimeError):
        tuner.ask()


def test_the_goal_keeps_its_parameters_and_ends_the_phase():
    tuner = start(xor_problem(), np.random.default_rng(0))
    tuner.ask()
    tuner.tell(5.0)
    reached = tuner.ask()
    tuner.tell(1.0, goal=True)  # lower, but the goal
    assert tuner.done and tuner.goal_evaluation == tuner.best_evaluation == 2
    assert tuner.best_fitness == 1.0
    np.testing.assert_array_equal(tuner.best_params, reached)


def test_a_fresh_checkpoint_is_strict_json():
    tuner = start(xor_problem("cmaes"), np.random.default_rng(0))
    state = json.loads(json.dumps(tuner.state(), allow_nan=False))
    assert state["best_fitness"] == "-inf" and state["strategy"] == "cmaes"
    assert restore(xor_problem("cmaes"), state).best_fitness == -math.inf


def test_a_checkpoint_fits_only_its_own_strategy_and_network():
    state = start(xor_problem("rim"), np.random.default_rng(0)).state()
    with pytest.raises(ValueError, match="'rim' checkpoint"):
        restore(xor_problem("cmaes"), state)
    other = TuningProblem.of(compile_genotype(pole_genotype(3, 1)), Config(), 10)
    with pytest.raises(ValueError, match="do not fit"):
        restore(other, state)


def test_a_tuning_phase_needs_a_budget():
    phenotype: Phenotype = compile_genotype(xor_genotype())
    with pytest.raises(ValueError, match="budget"):
        TuningProblem.of(phenotype, Config(), 0)
