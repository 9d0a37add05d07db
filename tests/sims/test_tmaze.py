"""The discrete T-maze against episodes worked out by hand from Sher's rules (docs/tmaze.md).

Python policies play through the same compiled `sense`/`act` the network's episode uses; hand-made
networks play through `TMaze.evaluate`. Every expected score is arithmetic on the rules: start
50, +1 or +0.2 at an arm's end, −0.4 per crash, 100 trials, rewards swapped from trial `swap`.
"""

from __future__ import annotations

import numpy as np
import pytest

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims import tmaze
from dxnn_db.sims.registry import make_scape, scape_spec

SEEDS = (0, 1, 7, 2024, 99_999)


def play(policy, episode_seed: int, ports: str = "book") -> np.ndarray:
    """The final state after `policy(x) -> action` (x: what a network would read) has played an
    evaluation; the policy may keep memory of its own."""
    code = tmaze.BOOK if ports == "book" else tmaze.DXNN2
    state = np.zeros(tmaze.STATE_LENGTH, dtype=np.int64)
    tmaze.start(state, tmaze.swap_trial(episode_seed))
    x = np.zeros(4)
    steps = 0
    while state[tmaze.TRIAL] < tmaze.TRIALS:
        tmaze.sense(state, code, x)
        tmaze.act(state, policy(x.copy()))
        steps += 1
    assert steps <= 3 * tmaze.TRIALS  # a trial ends within 3 steps whatever is done
    return state


def forward_then(turn):
    """Forward at the base (range ahead [0,1,0]), `turn` at the junction."""

    def policy(x):
        return tmaze.FORWARD if x[2] == 1.0 else turn

    return policy


def test_the_swap_trial_is_35_plus_1_to_30_and_keyed_by_the_episode_seed():
    swaps = [tmaze.swap_trial(seed) for seed in range(2000)]
    assert min(swaps) == 36 and max(swaps) == 65
    assert set(swaps) == set(range(36, 66))
    assert swaps == [tmaze.swap_trial(seed) for seed in range(2000)]


def test_what_the_sensors_read_at_each_sector():
    state = np.zeros(tmaze.STATE_LENGTH, dtype=np.int64)
    tmaze.start(state, 40)
    x = np.zeros(4)
    tmaze.sense(state, tmaze.BOOK, x)
    assert x.tolist() == [0.0, 0.0, 1.0, 0.0]  # base, facing north: [reward, range ×3]
    tmaze.sense(state, tmaze.DXNN2, x)
    assert x.tolist() == [0.0, 1.0, 0.0, 0.0]  # dxnn2: [range ×3, reward]
    assert not tmaze.act(state, tmaze.FORWARD)
    tmaze.sense(state, tmaze.BOOK, x)
    assert x.tolist() == [0.0, 1.0, 0.0, 1.0]  # the junction, walls left and right of the way on
    assert not tmaze.act(state, tmaze.RIGHT)
    tmaze.sense(state, tmaze.BOOK, x)
    assert x.tolist() == [1.0, 0.0, 0.0, 0.0]  # the right arm's end, facing east: reward 1
    assert tmaze.act(state, tmaze.LEFT)  # any action there collects it and ends the trial
    assert state[tmaze.FITNESS] == 510 and state[tmaze.POSITION] == tmaze.BASE
    tmaze.act(state, tmaze.FORWARD)
    tmaze.act(state, tmaze.LEFT)
    tmaze.sense(state, tmaze.BOOK, x)
    assert x.tolist() == [0.2, 0.0, 0.0, 0.0]  # the left end, facing west: reward 0.2


@pytest.mark.parametrize("seed", SEEDS)
def test_crashing_every_trial_scores_50_minus_40(seed):
    for action in (tmaze.RIGHT, tmaze.LEFT):  # the base has walls east and west
        state = play(lambda x, a=action: a, seed)
        assert tmaze.fitness_of(state) == 50 - 0.4 * 100 == 10.0
        assert state[tmaze.CRASHES] == 100
    state = play(forward_then(tmaze.FORWARD), seed)  # the junction has a wall north
    assert tmaze.fitness_of(state) == 10.0 and state[tmaze.CRASHES] == 100


@pytest.mark.parametrize("seed", SEEDS)
def test_always_right_or_always_left_at_the_junction(seed):
    swap = tmaze.swap_trial(seed)
    right = play(forward_then(tmaze.RIGHT), seed)
    assert right[tmaze.FITNESS] == 500 + 10 * swap + 2 * (100 - swap)
    assert (right[tmaze.HIGHS], right[tmaze.LOWS], right[tmaze.CRASHES]) == (swap, 100 - swap, 0)
    left = play(forward_then(tmaze.LEFT), seed)
    assert left[tmaze.FITNESS] == 500 + 2 * swap + 10 * (100 - swap)


def switcher():
    """Right until an arm gives 0.2, then the other arm: one exploratory trial after the swap."""
    memory = {"turn": tmaze.RIGHT}

    def policy(x):
        if x[0] == 0.2:
            memory["turn"] = tmaze.LEFT if memory["turn"] == tmaze.RIGHT else tmaze.RIGHT
        return tmaze.FORWARD if x[2] == 1.0 else memory["turn"]

    return policy


@pytest.mark.parametrize("seed", SEEDS)
def test_switching_after_one_exploratory_trial_is_the_optimum_149_2(seed):
    state = play(switcher(), seed)
    assert state[tmaze.FITNESS] == tmaze.OPTIMUM_TENTHS == 1492
    assert tmaze.fitness_of(state) == tmaze.OPTIMUM == 149.2
    assert (state[tmaze.HIGHS], state[tmaze.LOWS], state[tmaze.CRASHES]) == (99, 1, 0)


def test_the_dxnn2_output_thresholds():
    out = np.zeros(3)
    for value, action in ((0.34, tmaze.RIGHT), (0.33, tmaze.FORWARD), (-0.33, tmaze.FORWARD)):
        out[0] = value
        assert tmaze.action_of(out, tmaze.DXNN2) == action
    out[0] = -0.34
    assert tmaze.action_of(out, tmaze.DXNN2) == tmaze.LEFT
    # book: a turn only when strictly the largest; ties go forward
    for values, action in (
        ((0.5, 0.1, 0.2), tmaze.LEFT),
        ((0.1, 0.1, 0.2), tmaze.RIGHT),
        ((0.5, 0.1, 0.5), tmaze.FORWARD),
        ((0.5, 0.5, 0.1), tmaze.FORWARD),
    ):
        assert tmaze.action_of(np.array(values), tmaze.BOOK) == action


# -- hand-made networks through TMaze.evaluate ----------------------------------------------------


def neuron(number, layer, bias=None):
    return NeuronGene(
        number=number, layer=layer, activation="tanh", learning="none", generation=0, bias=bias
    )


def single(number, to, sensor, index, w):
    return SynapseGene(
        number=number,
        to_neuron=to,
        link_type="single",
        weights=(w,),
        from_sensor=sensor,
        sensor_index=index,
    )


def link(number, to, source, w):
    return SynapseGene(
        number=number, to_neuron=to, link_type="neuron", weights=(w,), from_neuron=source
    )


def book_genotype(neurons, synapses, outputs) -> Genotype:
    return Genotype(
        label="tmaze-hand/0",
        kind="neural",
        generation=0,
        sensors=(
            SensorGene(number=0, name="tmaze_reward", vector_length=1),
            SensorGene(number=1, name="tmaze_range", vector_length=3),
        ),
        actuators=(ActuatorGene(number=0, name="tmaze_turn", vector_length=3, inputs=outputs),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
    )


def latch_genotype() -> Genotype:
    """A memory neuron M that flips from −1 (go right) to +1 (go left) the first time the reward
    sensor reads 0.2: A = tanh(20r − 2) and B = tanh(20r − 8) differ by ~2 only at r = 0.2;
    M = tanh(6·M_prev + 8A − 8B − 2) holds either sign. Outputs: L = tanh(range_0 + M − 1),
    F = tanh(2·range_1), R = tanh(range_2 − M − 1): forward at the base (range [0, 1, 0]),
    the turn M says at the junction ([1, 0, 1])."""
    neurons = [
        neuron(1, 0.0, bias=-2.0),  # A
        neuron(2, 0.0, bias=-8.0),  # B
        neuron(3, 0.5, bias=-2.0),  # M
        neuron(4, 0.75, bias=-1.0),  # L
        neuron(5, 0.75),  # F
        neuron(6, 0.75, bias=-1.0),  # R
    ]
    synapses = [
        single(10, 1, 0, 0, 20.0),
        single(11, 2, 0, 0, 20.0),
        link(12, 3, 1, 8.0),
        link(13, 3, 2, -8.0),
        link(14, 3, 3, 6.0),  # M's own last output (same layer: the previous cycle)
        single(15, 4, 1, 0, 1.0),
        link(16, 4, 3, 1.0),
        single(17, 5, 1, 1, 2.0),
        single(18, 6, 1, 2, 1.0),
        link(19, 6, 3, -1.0),
    ]
    return book_genotype(neurons, synapses, (4, 5, 6))


def net_of(genotype):
    return compile_genotype(genotype).net


@pytest.mark.parametrize("seed", SEEDS)
def test_a_network_that_remembers_the_low_reward_scores_the_optimum(seed):
    net = net_of(latch_genotype())
    scape = make_scape("tmaze")
    result = scape.evaluate(net, seed)
    assert result.fitness == 149.2 and result.goal
    # the network is reset when an evaluation starts: the same again
    assert scape.evaluate(net, seed) == result
    # without the goal, the run would go on: the same fitness, no goal
    assert make_scape("tmaze", {"goal": "none"}).evaluate(net, seed).fitness == 149.2
    assert not make_scape("tmaze", {"goal": "none"}).evaluate(net, seed).goal


@pytest.mark.parametrize("seed", SEEDS)
def test_a_network_that_always_turns_right_crashes_every_trial(seed):
    # R = tanh(1) from its bias, L = F = 0: a right turn at the base, into its east wall
    neurons = [neuron(1, 0.5), neuron(2, 0.5), neuron(3, 0.5, bias=1.0)]
    net = net_of(book_genotype(neurons, [single(10, 1, 0, 0, 0.0)], (1, 2, 3)))
    assert make_scape("tmaze").evaluate(net, seed).fitness == 10.0


@pytest.mark.parametrize("seed", SEEDS)
def test_a_network_that_turns_right_at_the_junction(seed):
    # F = tanh(range_1), R = tanh(range_2): forward at the base, right at the junction
    neurons = [neuron(1, 0.5), neuron(2, 0.5), neuron(3, 0.5)]
    synapses = [single(10, 2, 1, 1, 1.0), single(11, 3, 1, 2, 1.0)]
    net = net_of(book_genotype(neurons, synapses, (1, 2, 3)))
    # the default (swap = "evaluation"): the swap trial from the episode seed and the network
    swap = tmaze.swap_trial(seed, tmaze.network_key(net))
    expected = (500 + 10 * swap + 2 * (100 - swap)) / 10
    assert make_scape("tmaze").evaluate(net, seed).fitness == expected
    assert not make_scape("tmaze").evaluate(net, seed).goal
    swap = tmaze.swap_trial(seed)  # swap = "phase": from the episode seed alone
    expected = (500 + 10 * swap + 2 * (100 - swap)) / 10
    assert make_scape("tmaze", {"swap": "phase"}).evaluate(net, seed).fitness == expected


def test_the_dxnn2_ports_with_a_constant_right_turn():
    genotype = Genotype(
        label="tmaze-hand/1",
        kind="neural",
        generation=0,
        sensors=(SensorGene(number=0, name="tmaze_all", vector_length=4),),
        actuators=(ActuatorGene(number=0, name="tmaze_move", vector_length=1, inputs=(1,)),),
        neurons=(neuron(1, 0.5, bias=0.5),),  # tanh(0.5) = 0.46 > 0.33: always right
        synapses=(single(10, 1, 0, 0, 0.0),),
    )
    scape = make_scape("tmaze", {"ports": "dxnn2"})
    assert scape.evaluate(net_of(genotype), 3).fitness == 10.0
    with pytest.raises(ValueError, match="needs a network of 4 inputs and 3 outputs"):
        make_scape("tmaze").evaluate(net_of(genotype), 3)


def test_the_spec_follows_the_ports_option():
    spec = scape_spec("tmaze")
    sensors, actuators = spec.morphology({"ports": "dxnn2"})
    assert [(p.name, p.vector_length) for p in sensors + actuators] == [
        ("tmaze_all", 4),
        ("tmaze_move", 1),
    ]
    sensors, actuators = spec.morphology({})
    assert [p.vector_length for p in sensors] == [1, 3] and actuators[0].vector_length == 3


def test_swap_evaluation_draws_per_network_and_repeats_for_the_same_one():
    # the junction-right network scores 70 + 0.8·S: its fitness shows which swap trial it met
    neurons = [neuron(1, 0.5), neuron(2, 0.5), neuron(3, 0.5)]

    def net_with(weight):
        synapses = [single(10, 2, 1, 1, 1.0), single(11, 3, 1, 2, weight)]
        return net_of(book_genotype(neurons, synapses, (1, 2, 3)))

    nets = [net_with(0.5 + k / 100) for k in range(40)]
    phase = make_scape("tmaze", {"swap": "phase"})
    per_network = make_scape("tmaze")  # the default
    # "phase": one swap trial for the episode seed, whatever the network
    assert len({phase.evaluate(net, 7).fitness for net in nets}) == 1
    scores = [per_network.evaluate(net, 7).fitness for net in nets]
    assert len(set(scores)) > 10
    for net, score in zip(nets, scores, strict=True):
        swap = tmaze.swap_trial(7, tmaze.network_key(net))
        assert score == (500 + 10 * swap + 2 * (100 - swap)) / 10
        assert per_network.evaluate(net, 7).fitness == score  # the same network: the same draw
    # a network that adapts scores the optimum under either
    assert per_network.evaluate(net_of(latch_genotype()), 7).fitness == 149.2


def test_the_sweep_tells_an_adapting_network_from_a_lucky_one():
    adapting = net_of(latch_genotype())
    assert tmaze.sweep(adapting) == [149.2] * 30
    report = make_scape("tmaze").solution_report(adapting)
    assert report == {"swap_sweep_mean": 149.2, "swap_sweep_optimal": 30, "swap_sweep_trials": 30}
    neurons = [neuron(1, 0.5), neuron(2, 0.5), neuron(3, 0.5)]
    synapses = [single(10, 2, 1, 1, 1.0), single(11, 3, 1, 2, 1.0)]
    always_right = net_of(book_genotype(neurons, synapses, (1, 2, 3)))
    scores = tmaze.sweep(always_right)
    assert scores == [(500 + 10 * s + 2 * (100 - s)) / 10 for s in range(36, 66)]
    assert (
        max(scores) == 122.0
        and make_scape("tmaze").solution_report(always_right)["swap_sweep_optimal"] == 0
    )


def test_the_network_key_covers_a_plastic_substrate_s_rule():
    """An iterative substrate's weights start at 0 for every CPPN: its key must read the rule."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import seed_genotype

    config = resolve("tmaze", sets=["core=substrate", "substrate_plasticity=iterative"])
    nets = [
        compile_genotype(
            seed_genotype(scape_spec("tmaze"), config, np.random.default_rng(k), f"t/{k}")
        ).agent_net
        for k in range(2)
    ]
    assert np.array_equal(nets[0].params, nets[1].params)  # all zero
    assert tmaze.network_key(nets[0]) != tmaze.network_key(nets[1])
    assert tmaze.network_key(nets[0]) == tmaze.network_key(nets[0]._replace())


def test_episode_inputs_are_what_the_network_reads():
    net = net_of(latch_genotype())
    scape = make_scape("tmaze")
    inputs = scape.episode_inputs(net, 5)
    assert inputs.shape == (300, 4)  # the optimal network: 3 steps a trial, no crash
    assert inputs[0].tolist() == [0.0, 0.0, 1.0, 0.0] and inputs[1].tolist() == [0.0, 1.0, 0.0, 1.0]
    assert inputs[2].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert sum(row[0] == 0.2 for row in inputs) == 1  # the one exploratory trial
    swap = tmaze.swap_trial(5, tmaze.network_key(net))
    assert inputs[3 * swap].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert inputs[3 * swap + 2].tolist() == [0.2, 0.0, 0.0, 0.0]
