"""`dxnn report` and `dxnn status` of steady-state Flatland runs show what such a run has —
`world_stat` curves per species, every life, both species' champions, the dead pool — on a
small flatland-food run and a small predators-vs-prey run."""

from __future__ import annotations

import json
import re

import pytest
from PIL import Image
from sqlalchemy import select

from dxnn_db.analysis.queries import find_population
from dxnn_db.analysis.status import population_detail, steady_lines
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models import Agent, Life, PoolEntry, WorldStat
from dxnn_db.store import open_store

SMALL = ["population_size=3", "scape.world={max_age = 800}", "max_evaluations=600"]
STEADY_PNGS = ["world-fitness", "lives", "world-neurons", "world-diversity", "operators"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('steady') / 'runs.sqlite'}"
    store = open_store(url)
    names = {}
    for scape in ("flatland-food", "flatland-predprey"):
        name, _ = new_population(store, scape, resolve(scape, sets=SMALL), seed=3)
        make_driver(store, name).run()
        names[scape] = name
    yield store, url, names
    store.dispose()


def _expected_champion(store, name: str, species: str) -> tuple[int, float]:
    """The rule, from the rows: the fittest of the living agents and the dead pool (ties: fewer
    neurons, then the lower serial)."""
    with store.read() as session:
        population = find_population(session, name)
        pool = session.execute(
            select(Agent.serial, PoolEntry.fitness, Agent.neuron_count)
            .join(Agent, Agent.id == PoolEntry.agent_id)
            .where(
                PoolEntry.population_id == population.id,
                PoolEntry.species == species,
                PoolEntry.left_at.is_(None),
            )
        ).all()
        living = session.execute(
            select(Agent.serial, Agent.fitness, Agent.neuron_count).where(
                Agent.population_id == population.id,
                Agent.species == species,
                Agent.status == "alive",
                Agent.fitness.is_not(None),
            )
        ).all()
    serial, fitness, _ = sorted([*pool, *living], key=lambda c: (-c[1], c[2], c[0]))[0]
    return serial, fitness


@pytest.mark.parametrize("scape", ["flatland-food", "flatland-predprey"])
def test_the_report_of_a_steady_state_run_has_its_own_panels(runs, scape, dxnn_inprocess, tmp_path):
    store, url, names = runs
    name = names[scape]
    species = ["prey"] if scape == "flatland-food" else ["prey", "predator"]
    out = tmp_path / "report"
    done = dxnn_inprocess("report", name, "-o", str(out), "--db", url)
    assert done.returncode == 0, done.stderr
    pngs = sorted(p.stem for p in out.glob("*.png"))
    expected = [*STEADY_PNGS, *(f"{kind}-{s}" for s in species for kind in ("champion", "lineage"))]
    assert set(expected) <= set(pngs)
    assert not {"fitness-generations", "diversity-generations", "family"} & set(pngs)
    for stem in pngs:
        with Image.open(out / f"{stem}.png") as image:
            darkest, lightest = image.convert("L").getextrema()
            assert darkest < 100 and lightest > 200, stem
    page = (out / "index.html").read_text()
    assert "no data recorded yet" not in page
    assert page.count('<img src="data:image/png;base64,') == len(pngs)
    with store.read() as session:
        population = find_population(session, name)
        for each in species:
            lives = session.scalars(
                select(Life).where(Life.population_id == population.id, Life.species == each)
            ).all()
            stats = session.scalars(
                select(WorldStat).where(
                    WorldStat.population_id == population.id, WorldStat.species == each
                )
            ).all()
            assert lives and stats
            assert f"<h2>{each}</h2>" in page
            assert f"Dead pool of the {each} now" in page
            serial, _ = _expected_champion(store, name, each)
            assert f"The {each} champion&#x27;s network, {name}/{serial}" in page
            assert f"Lineage of the {each} champion {name}/{serial}: its ancestors" in page
            card = page.split(f"<h2>{each}</h2>")[1].split("</table>")[0]
            assert re.search(rf"<th>lives</th><td>{len(lives)}</td>", card), card


def test_status_of_predators_vs_prey_shows_both_species(runs, dxnn_inprocess):
    store, url, names = runs
    name = names["flatland-predprey"]
    with store.read() as session:
        row = population_detail(session, find_population(session, name))
        population = find_population(session, name)
        lives = {
            species: len(
                session.scalars(
                    select(Life.id).where(
                        Life.population_id == population.id, Life.species == species
                    )
                ).all()
            )
            for species in ("prey", "predator")
        }
    assert [s["species"] for s in row["species"]] == ["prey", "predator"]
    for each in row["species"]:
        serial, fitness = _expected_champion(store, name, each["species"])
        assert each["champion"] == f"{name}/{serial}" and each["champion fitness"] == fitness
        assert each["lives"] == lives[each["species"]] and each["world_stat"]
        assert each["living"] == 3 and each["dead pool"] <= 3
    # the first species' champion is the run's own
    assert row["species"][0]["champion"] == row["champion"]
    lines = steady_lines(row)
    assert lines[0].startswith(f"prey: {lives['prey']:,} lives")
    assert lines[1].startswith(f"predator: {lives['predator']:,} lives")
    assert "champion " + row["species"][1]["champion"] in lines[1]
    assert lines[2].startswith("statistics") and "pool best" in lines[3]
    assert re.search(r"\s500\s+predator\s", lines[3]), lines[3]
    # the JSON form has it too
    shown = dxnn_inprocess("status", name, "--format", "json", "--db", url)
    assert shown.returncode == 0, shown.stderr
    assert [s["species"] for s in json.loads(shown.stdout)["species"]] == ["prey", "predator"]


def test_a_generational_run_has_no_steady_state_part(sqlite_store):
    name, _ = new_population(sqlite_store, "xor", resolve("xor"), seed=1)
    with sqlite_store.read() as session:
        row = population_detail(session, find_population(session, name))
    assert "species" not in row and steady_lines(row) == []


def test_list_names_each_species_champion(runs, dxnn_inprocess):
    store, url, names = runs
    listed = dxnn_inprocess("list", "--db", url)
    assert listed.returncode == 0, listed.stderr
    lines = {line.split()[0]: line for line in listed.stdout.splitlines()[1:]}
    prey, _ = _expected_champion(store, names["flatland-predprey"], "prey")
    predator, _ = _expected_champion(store, names["flatland-predprey"], "predator")
    pp = names["flatland-predprey"]
    assert f"{pp}/{prey} (prey), {pp}/{predator} (predator)" in lines[pp], listed.stdout
    food, fitness = _expected_champion(store, names["flatland-food"], "prey")
    assert f"{names['flatland-food']}/{food} " in lines[names["flatland-food"]]
    assert "(prey)" not in lines[names["flatland-food"]]  # one species: the run's champion
    rows = json.loads(dxnn_inprocess("list", "--format", "json", "--db", url).stdout)
    by_name = {row["name"]: row for row in rows}
    assert [c["species"] for c in by_name[pp]["species_champions"]] == ["prey", "predator"]
    assert by_name[pp]["species_champions"][1]["champion"] == f"{pp}/{predator}"
    assert by_name[names["flatland-food"]]["species_champions"][0]["fitness"] == fitness


GAINS_SQL = """
SELECT m.operator, AVG(t.fitness - (
           SELECT d.fitness FROM dead_pool d
            WHERE d.agent_id = a.parent_id AND d.entered_at <= a.born_generation
              AND (d.left_at IS NULL OR d.left_at >= a.born_generation)
            ORDER BY d.entered_at DESC LIMIT 1)) AS gain,
       COUNT(*) AS measured
  FROM agent a
  JOIN (SELECT DISTINCT agent_id, operator FROM mutation) m ON m.agent_id = a.id
  JOIN tuning t ON t.agent_id = a.id AND t.generation = 0
 WHERE a.population_id = :pid AND EXISTS (
           SELECT 1 FROM dead_pool d
            WHERE d.agent_id = a.parent_id AND d.entered_at <= a.born_generation
              AND (d.left_at IS NULL OR d.left_at >= a.born_generation))
 GROUP BY m.operator
"""


@pytest.mark.parametrize("scape", ["flatland-food", "flatland-predprey"])
def test_the_operator_figure_of_a_steady_run_measures_its_offspring(runs, scape):
    """operator_effect pairs tuning rows by generation and measures nothing here; the report's
    figure takes each offspring's first phase against its parent's dead-pool fitness when drawn."""
    from sqlalchemy import text

    from dxnn_db.analysis.run_report import gather
    from dxnn_db.analysis.steady import operator_gains

    store, _, names = runs
    with store.read() as session:
        population = find_population(session, names[scape])
        gains = operator_gains(session, population)
        expected = {
            operator: (gain, measured)
            for operator, gain, measured in session.execute(text(GAINS_SQL), {"pid": population.id})
        }
        view = session.execute(
            text("SELECT SUM(measured) FROM operator_effect WHERE population = :n"),
            {"n": names[scape]},
        ).scalar()
        data = gather(session, names[scape])
    assert not view  # why the steady-state report measures them itself
    measured = {op: (gain, n) for op, gain, n in gains if n}
    assert measured and set(measured) == set(expected)
    for operator, (gain, n) in measured.items():
        assert n == expected[operator][1] and gain == pytest.approx(expected[operator][0])
    assert data.operators == gains
    # the lineages too: each step's fitness is its first phase's (the query's is by generation)
    with store.read() as session:
        population = find_population(session, names[scape])
        first = session.execute(
            text(
                "SELECT a.serial, t.fitness FROM agent a JOIN tuning t ON t.agent_id = a.id"
                " WHERE a.population_id = :pid AND t.generation = 0"
            ),
            {"pid": population.id},
        ).all()
    first = dict(first)
    assert set(data.lineages) == {each.species for each in data.species}
    assert data.summary["champion ancestors"] == len(data.lineages["prey"]) - 1
    for steps in data.lineages.values():
        assert steps and [step["fitness"] for step in steps] == [first[s["serial"]] for s in steps]
