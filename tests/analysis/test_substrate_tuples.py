"""`dxnn show --tuples` of a substrate agent: the Core's real sensors and actuators are the
substrate's ports, a Substrate tuple follows it, and the CPPN's own are CPPs and CEPs."""

from __future__ import annotations

from substrate_genotypes import add_agents, image_substrate, substrate_genotype, xor_population

from dxnn_db.analysis.tuples import render
from dxnn_db.store import open_store


def test_a_substrate_core_prints_its_substrate_tuple():
    genotype = image_substrate("boxes-1/3")
    dxnn, core, substrate, *neurons = render(genotype, 7, []).splitlines()
    assert dxnn == (
        "{Id: {boxes-1/3,dxnn}, Core_Id: {7,core}, ElementList: [{{-1,0},cpp}, {{-1,1},cpp}, "
        "{{0.0,0},neuron}, {{0.5,1},neuron}, {{1,0},cep}]}"
    )
    assert core.startswith(
        "{Id: {7,core}, Type: substrate, SensorList: [{{input,0}, field, 121, [11, 11]}], "
        "ActuatorList: [{{output,0}, guess, 121, [11, 11]}], "
        "CPPList: [{{{-1,0},cpp}, cartesian, 8}, {{{-1,1},cpp}, cartesian_distance, 1}], "
        "CEPList: [{{{1,0},cep}, set_weight, 1, [{{0.5,1},neuron}]}], "
        "Substrate_Id: {7,substrate}, "
    )
    assert substrate == (
        "{Id: {7,substrate}, Densities: [0, 1, 3, 3], Dimensions: 4, LinkForm: l2l_feedforward, "
        "Plasticity: none, Mapping: {set_weight, Threshold: 0.2, Scale: 3.0, Saturation: 3.1415}, "
        "InputList: [{{input,0}, field, 121, [11, 11]}], "
        "OutputList: [{{output,0}, guess, 121, [11, 11]}], "
        "CPPIds: [{{-1,0},cpp}, {{-1,1},cpp}], CEPIds: [{{1,0},cep}]}"
    )
    assert len(neurons) == 2
    assert neurons[0].startswith(
        "{Id: {{0.0,0},neuron}, InputList: [{{{{-1,0},cpp},block}, 8}, {{{{-1,1},cpp},block}, 1}, "
    )
    assert "OutputList: [{{1,0},cep}]" in neurons[1]
    assert "sensor}" not in "".join(neurons) and "actuator}" not in "".join(neurons)


def test_dxnn_show_tuples_of_a_stored_substrate_agent(sqlite_url, dxnn_inprocess):
    store = open_store(sqlite_url)
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((_, core_id),) = add_agents(session, population, [image_substrate("xor-1/100")])
    store.dispose()
    result = dxnn_inprocess("show", "xor-1/100", "--tuples", "--db", sqlite_url)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[2].startswith(f"{{Id: {{{core_id},substrate}}, Densities: [0, 1, 3, 3], ")
    assert lines[2:] == render(image_substrate("xor-1/100"), core_id, []).splitlines()[2:]
    neural = dxnn_inprocess("show", "xor-1/0", "--tuples", "--db", sqlite_url)
    assert "substrate" not in neural.stdout and "{{-1,0},sensor}" in neural.stdout


def test_the_substrate_tuple_names_a_recurrent_plastic_substrates_modes_and_cep():
    genotype = substrate_genotype("xor-1/4", link_form="jordan_recurrent", plasticity="abcn")
    _, core, substrate, *_ = render(genotype, 9, []).splitlines()
    assert "CPPList: [{{{-1,0},cpp}, iow, 3}, {{{-1,1},cpp}, cartesian, 6}], " in core
    assert "CEPList: [{{{1,0},cep}, set_abcn, 5, [{{0.5,1},neuron}, {{0.5,2},neuron}, " in core
    assert substrate.startswith(
        "{Id: {9,substrate}, Densities: [1, 1, 3], Dimensions: 3, LinkForm: jordan_recurrent, "
        "Plasticity: abcn, Mapping: {set_abcn, Threshold: 0.33, Scale: 1.0, Saturation: 3.1415}, "
    )
