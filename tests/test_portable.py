"""The portable genotype file: exact round trips and one-line errors for bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from genotype_strategies import genotypes
from hypothesis import given
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.errors import GenotypeError
from dxnn_db.evolution.initialize import create_population
from dxnn_db.evolution.transfer import export_agent
from dxnn_db.models import Agent
from dxnn_db.portable import genotype_from_dict, genotype_to_dict


@given(genotypes())
def test_dict_round_trip_is_exact(genotype):
    document = json.loads(json.dumps(genotype_to_dict(genotype)))
    assert genotype_from_dict(document, genotype.label, "file") == genotype


def _export(dxnn, db, tmp_path: Path, agent: str = "xor-1/0") -> dict:
    path = tmp_path / "agent.json"
    result = dxnn("export", agent, "-o", str(path), "--db", db)
    assert result.returncode == 0, result.stderr
    return json.loads(path.read_text())


def test_cli_export_import_export_is_exact(dxnn, db_url, tmp_path):
    assert dxnn("init", "xor", "--seed", "4", "--db", db_url).returncode == 0
    first = _export(dxnn, db_url, tmp_path)
    result = dxnn("import", str(tmp_path / "agent.json"), "--population", "copies", "--db", db_url)
    assert result.returncode == 0, result.stderr
    assert "copies/0" in result.stdout
    second = _export(dxnn, db_url, tmp_path, "copies/0")
    for document in (first, second):
        document.pop("source")
    assert first == second


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d.update(format="other"), "not a dxnn genotype file"),
        (lambda d: d.update(version=99), "format version 99 is not supported"),
        (lambda d: d["neurons"][0].update(layer=1.5), "$.neurons[0].layer must lie in [0, 1)"),
        (lambda d: d["neurons"][0].update(activation="nope"), "unknown activation function 'nope'"),
        (lambda d: d["synapses"][0].update(weights=[1.0]), "has 1 weights for 2 input values"),
        (lambda d: d["synapses"][0].update(to=9), "neuron 9 does not exist"),
        (lambda d: d["synapses"][0].pop("weights"), "$.synapses[0].weights is missing"),
        (lambda d: d["sensors"][0].update(name="other"), "do not match scape 'xor'"),
        (lambda d: d.update(scape="nope"), "unknown scape 'nope'"),
    ],
)
def test_bad_files_are_refused_in_one_line_and_store_nothing(
    dxnn, sqlite_store, tmp_path, edit, words
):
    sqlite_url = sqlite_store.url
    with sqlite_store.transaction() as session:
        config = resolve("xor", sets=["population_size=1"])
        population = create_population(session, name="xor-1", scape="xor", config=config, seed=4)
        document = export_agent(session, population, session.scalars(select(Agent)).one())
    edit(document)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(document))
    result = dxnn("import", str(bad), "--population", "target", "--db", sqlite_url)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert dxnn("show", "target", "--db", sqlite_url).returncode == 2  # nothing was stored


def test_unreadable_files(dxnn, sqlite_url, tmp_path):
    (tmp_path / "junk.json").write_text("{not json")
    for path, words in (
        (tmp_path / "missing.json", "does not exist"),
        (tmp_path / "junk.json", "not valid JSON"),
    ):
        result = dxnn("import", str(path), "--db", sqlite_url)
        assert result.returncode == 2 and words in result.stderr


def test_missing_fields_name_their_path():
    with pytest.raises(GenotypeError, match=r"\$\.core is missing"):
        genotype_from_dict({}, "x", "f")


def test_an_export_records_its_scape_options_and_they_travel(dxnn_inprocess, sqlite_url, tmp_path):
    """A network evolved on NEAT's double-pole variant is exported as such; importing it makes a
    population of that variant; `dxnn eval` of the file runs that variant; a file without the
    field (written before it existed) means the scape's defaults."""
    dxnn = dxnn_inprocess
    init = ("init", "dpb-v", "--seed", "2", "--set", "scape.variant=neat", "--db", sqlite_url)
    assert dxnn(*init).returncode == 0
    document = _export(dxnn, sqlite_url, tmp_path, "dpb-v-1/0")
    assert document["scape_options"]["variant"] == "neat"
    path = tmp_path / "agent.json"
    assert dxnn("import", str(path), "--population", "neat", "--db", sqlite_url).returncode == 0
    old = dict(document)
    old.pop("scape_options")
    (tmp_path / "old.json").write_text(json.dumps(old))
    result = dxnn("import", str(tmp_path / "old.json"), "--population", "old", "--db", sqlite_url)
    assert result.returncode == 0, result.stderr
    from dxnn_db.store import open_store

    store = open_store(sqlite_url)
    with store.read() as session:
        from dxnn_db.models import Population

        variants = {
            p.name: p.config["scape"].get("variant") for p in session.scalars(select(Population))
        }
    store.dispose()
    assert variants == {"dpb-v-1": "neat", "neat": "neat", "old": "gomez"}
    neat = json.loads(dxnn("eval", str(path), "--format", "json").stdout)
    gomez = json.loads(dxnn("eval", str(tmp_path / "old.json"), "--format", "json").stdout)
    assert (neat["scape_options"]["variant"], gomez["scape_options"]["variant"]) == (
        "neat",
        "gomez",
    )
    assert neat["generalization"] != gomez["generalization"]  # the physics differ


def test_a_file_imports_into_a_new_population_with_its_own_weight_clamp(
    dxnn_inprocess, sqlite_url, tmp_path
):
    dxnn = dxnn_inprocess
    sets = ("--set", "weight_clamp=100", "--set", "init_weight_range=80")
    assert dxnn("init", "xor", "--seed", "5", *sets, "--db", sqlite_url).returncode == 0
    document = _export(dxnn, sqlite_url, tmp_path, "xor-1/0")
    weights = [abs(w) for synapse in document["synapses"] for w in synapse["weights"]]
    assert max(weights) > 10 * 3.1416  # beyond the default clamp: the case that was refused
    result = dxnn(
        "import", str(tmp_path / "agent.json"), "--population", "wide", "--db", sqlite_url
    )
    assert result.returncode == 0, result.stderr
    again = _export(dxnn, sqlite_url, tmp_path, "wide/0")
    assert again["weight_clamp"] == 100 and again["synapses"] == document["synapses"]
