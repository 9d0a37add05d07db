"""Substrate cores in the portable genotype file: exact round trips (dict, and rows -> file ->
genotype), and one-line errors naming what is wrong."""

from __future__ import annotations

import copy
import json

import pytest
from hypothesis import given
from sqlalchemy import select
from substrate_genotypes import (
    MODE_SUBSTRATES,
    add_agents,
    image_substrate,
    substrate_genotype,
    substrate_genotypes,
    xor_population,
)

from dxnn_db.errors import GenotypeError
from dxnn_db.evolution.transfer import export_agent
from dxnn_db.genotype import PortGene
from dxnn_db.models import Agent, Population
from dxnn_db.models.convert import load_genotype
from dxnn_db.portable import genotype_from_dict, genotype_to_dict
from dxnn_db.store import open_store

SUBSTRATES = {
    "no_geo, depth 1": substrate_genotype("f"),
    "11x11, depth 0": image_substrate("f"),
    "3 dimensions, every CPP": substrate_genotype(
        "f",
        cpps=(
            "cartesian",
            "centripetal_distances",
            "cartesian_distance",
            "cartesian_coord_diffs",
            "cartesian_gaussed_coord_diffs",
            "spherical",
        ),
    ),
    "two input sheets, depth 2": substrate_genotype(
        "f",
        inputs=(PortGene(0, "a", 6, (3, 2)), PortGene(1, "b", 4)),
        outputs=(PortGene(0, "c", 2, (2, 1)),),
        depth=2,
        hidden=4,
    ),
}
SUBSTRATES.update({name: substrate_genotype("f", **mode) for name, mode in MODE_SUBSTRATES.items()})


@pytest.mark.parametrize("genotype", SUBSTRATES.values(), ids=SUBSTRATES.keys())
def test_a_substrate_core_round_trips_exactly(genotype):
    document = json.loads(json.dumps(genotype_to_dict(genotype)))
    assert genotype_from_dict(document, "f", "file") == genotype
    substrate = document["core"]["substrate"]
    assert set(substrate) == {
        "densities", "link_form", "plasticity", "weight_threshold", "weight_scale",
        "weight_saturation", "inputs", "outputs",
    }  # fmt: skip
    assert substrate["densities"] == list(genotype.substrate.densities)
    assert substrate["inputs"][0] == {
        "number": 0,
        "name": genotype.substrate.inputs[0].name,
        "vector_length": genotype.substrate.inputs[0].vector_length,
        "geometry": list(genotype.substrate.inputs[0].geometry),
    }


def test_a_neural_core_file_has_no_substrate_key(store):
    with store.transaction() as session:
        xor_population(session, size=1)
    with store.read() as session:
        agent = session.scalars(select(Agent)).one()
        assert "substrate" not in genotype_to_dict(load_genotype(session, agent.id))["core"]


def test_rows_to_file_to_genotype_is_exact(store):
    genotype = image_substrate("xor-1/100")
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((agent_id, _),) = add_agents(session, population, [genotype])
    with store.read() as session:
        agent = session.get(Agent, agent_id)
        population = session.get(Population, agent.population_id)
        document = json.loads(json.dumps(export_agent(session, population, agent)))
    assert document["core"]["kind"] == "substrate"
    assert genotype_from_dict(document, "xor-1/100", "file") == genotype


def _substrate(document):
    return document["core"]["substrate"]


BAD = [
    (lambda d: d["core"].pop("substrate"), "$.core.substrate is missing"),
    (lambda d: d["core"].update(substrate=[]), "$.core.substrate must be an object"),
    (lambda d: _substrate(d).pop("densities"), "$.core.substrate.densities is missing"),
    (lambda d: _substrate(d).update(densities=[1, 1]), "densities [1, 1] must be 3 numbers"),
    (lambda d: _substrate(d).update(densities=[1, 0, 3]), "then resolutions >= 1"),
    (lambda d: _substrate(d).update(densities=[1, 1.5, 3]), "densities[1] must be an integer"),
    (lambda d: _substrate(d).update(link_form="jordan"), "unknown substrate link form 'jordan'"),
    (
        lambda d: _substrate(d).update(plasticity="hebbian"),
        "unknown substrate plasticity 'hebbian'",
    ),
    (
        lambda d: _substrate(d).update(plasticity="abcn"),
        "of plasticity 'abcn' must be its CEP (set_abcn of 5), not 'set_weight' of 1",
    ),
    (
        lambda d: d["sensors"].append(dict(number=1, name="iow", vector_length=3)),
        "CPP iow (sensor 1) reads a link's state, which only a plastic substrate",
    ),
    (lambda d: _substrate(d).update(weight_threshold=1.0), "threshold 1.0 is not in [0, 1)"),
    (lambda d: _substrate(d).update(weight_scale=0), "weight scale must be > 0"),
    (lambda d: _substrate(d).update(weight_saturation="pi"), "must be a finite number"),
    (lambda d: _substrate(d).update(outputs=[]), "at least one input port and one output port"),
    (lambda d: _substrate(d).update(inputs={}), "$.core.substrate.inputs must be a list"),
    (
        lambda d: _substrate(d)["inputs"][0].update(geometry=[2, 3]),
        "input port xor_input has geometry [2, 3] for 2 values",
    ),
    (
        lambda d: _substrate(d)["outputs"][0].pop("name"),
        "$.core.substrate.outputs[0].name is missing",
    ),
    (
        lambda d: _substrate(d)["inputs"].append(dict(_substrate(d)["inputs"][0])),
        "two substrate input ports share a number",
    ),
    (
        lambda d: d["sensors"][0].update(name="xor_input"),
        "must be a CPP of a 3-dimensional substrate",
    ),
    (lambda d: d["sensors"][0].update(vector_length=4), "CPP cartesian gives 6 values, not 4"),
    (
        lambda d: d["actuators"][0].update(name="xor_output"),
        "must be its CEP (set_weight of 1, weight_expression of 2), not 'xor_output' of 1",
    ),
    (lambda d: d["core"].update(kind="neural"), "$.core.substrate must be absent"),
    (
        lambda d: d["actuators"].append(dict(d["actuators"][0], number=1)),
        "exactly one CEP (one of set_weight, weight_expression for plasticity 'none'), not 2",
    ),
    (
        lambda d: d["actuators"][0].update(name="delta_weight"),
        "of plasticity 'none' must be its CEP (set_weight of 1, weight_expression of 2), not "
        "'delta_weight' of 1",
    ),
    (
        lambda d: d["actuators"][0].update(name="weight_expression"),
        "not 'weight_expression' of 1",
    ),
    (
        lambda d: d["actuators"][0].update(
            name="weight_expression", vector_length=2, inputs=[1, 1, 0]
        ),
        "actuator 0 has 3 inputs for a vector of 2",
    ),
]


@pytest.mark.parametrize("edit, words", BAD, ids=[words for _, words in BAD])
def test_a_bad_substrate_is_refused_in_one_line_naming_it(edit, words):
    document = json.loads(json.dumps(genotype_to_dict(substrate_genotype("f"))))
    broken = copy.deepcopy(document)
    edit(broken)
    with pytest.raises(GenotypeError) as raised:
        genotype_from_dict(broken, "f", "agent.json")
    message = str(raised.value)
    assert words in message and message.startswith("agent.json: "), message
    assert "\n" not in message


@given(substrate_genotypes())
def test_any_substrate_core_round_trips_exactly_through_the_file(genotype):
    document = json.loads(json.dumps(genotype_to_dict(genotype)))
    assert genotype_from_dict(document, genotype.label, "file") == genotype


def test_a_substrate_champion_exported_and_imported_is_the_same_agent(tmp_path, dxnn_inprocess):
    """dxnn export then dxnn import: the substrate agent arrives whole; a file whose port has
    another geometry than the scape's is refused in one line, and nothing is written."""
    url = f"sqlite:///{tmp_path / 'p.sqlite'}"
    sets = ["--set", "core=substrate", "--set", "population_size=3", "--max-generations", "2"]
    run = dxnn_inprocess("run", "dpb-nv", "--name", "p", "--seed", "2", *sets, "--db", url)
    assert run.returncode == 0, run.stderr
    path = tmp_path / "champion.json"
    assert dxnn_inprocess("export", "p", "-o", str(path), "--db", url).returncode == 0
    imported = dxnn_inprocess("import", str(path), "--db", url)
    assert imported.returncode == 0, imported.stderr
    document = json.loads(path.read_text())
    document["core"]["substrate"]["inputs"][0]["geometry"] = [3]
    bent = tmp_path / "bent.json"
    bent.write_text(json.dumps(document))
    refused = dxnn_inprocess("import", str(bent), "--db", url)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "substrate input port pole_angles 3 [3] is none of the ports" in refused.stderr
    store = open_store(url)
    with store.read() as session:
        newest = session.scalar(select(Agent.id).order_by(Agent.id.desc()).limit(1))
        arrived = load_genotype(session, newest, "x")  # the imported agent
    store.dispose()
    exported = genotype_from_dict(json.loads(path.read_text()), "x", str(path))
    assert arrived.kind == "substrate"
    assert genotype_to_dict(arrived) == genotype_to_dict(exported)


def test_recurrent_plastic_and_leo_agents_export_import_and_check_whole(tmp_path, dxnn_inprocess):
    """Issue 26's modes through the commands: stored agents pass `dxnn db check`, `dxnn export`
    writes their link form, plasticity, iow CPP and CEP, `dxnn import` brings each back equal,
    and the database still passes the check; `dxnn show` prints the modes."""
    url = f"sqlite:///{tmp_path / 'p.sqlite'}"
    genotypes = [
        substrate_genotype(f"xor-1/{100 + i}", **mode)
        for i, mode in enumerate(MODE_SUBSTRATES.values())
    ]
    store = open_store(url)
    with store.transaction() as session:
        population = xor_population(session, size=1)
        add_agents(session, population, genotypes)
    checked = dxnn_inprocess("db", "check", "--db", url)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    for genotype in genotypes:
        path = tmp_path / f"{genotype.label.replace('/', '-')}.json"
        exported = dxnn_inprocess("export", genotype.label, "-o", str(path), "--db", url)
        assert exported.returncode == 0 and exported.stderr == "", exported.stderr
        document = json.loads(path.read_text())
        substrate = document["core"]["substrate"]
        assert (substrate["link_form"], substrate["plasticity"]) == (
            genotype.substrate.link_form,
            genotype.substrate.plasticity,
        )
        assert [s["name"] for s in document["sensors"]] == [s.name for s in genotype.sensors]
        assert document["actuators"][0]["name"] == genotype.actuators[0].name
        imported = dxnn_inprocess("import", str(path), "--db", url)
        assert imported.returncode == 0, imported.stderr
        with store.read() as session:
            newest = session.scalar(select(Agent.id).order_by(Agent.id.desc()).limit(1))
            arrived = load_genotype(session, newest, genotype.label)
        assert arrived == genotype
        shown = dxnn_inprocess("show", genotype.label, "--db", url)
        assert shown.returncode == 0, shown.stderr
        assert (
            f"{genotype.substrate.link_form}, plasticity {genotype.substrate.plasticity}, "
            in shown.stdout
        )
        assert f"CEP {genotype.actuators[0].name}, " in shown.stdout
    checked = dxnn_inprocess("db", "check", "--db", url)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    store.dispose()
