"""A substrate core as rows: saved and loaded whole (batched), cloned with its substrate, and
removed with its genotype, its population or its core (the cascades, with SQLite's foreign keys
on)."""

from __future__ import annotations

import dataclasses
import uuid

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sqlalchemy import event, func, select, text
from sqlalchemy.exc import IntegrityError
from substrate_genotypes import (
    MODE_SUBSTRATES,
    add_agents,
    image_substrate,
    substrate_genotype,
    substrate_genotypes,
    xor_population,
)

from dxnn_db import catalog
from dxnn_db.analysis.check import check
from dxnn_db.models import Agent, Core, Substrate, SubstratePort
from dxnn_db.models.convert import fingerprint_of, load_genotype, load_genotypes
from dxnn_db.models.housekeeping import delete_population
from dxnn_db.models.storage import RunStorage
from dxnn_db.mutators.clone import clone_agent, delete_genotype


def _count(session, model) -> int:
    return session.scalar(select(func.count()).select_from(model))


def test_a_substrate_core_round_trips_through_its_rows(store):
    genotype = substrate_genotype("xor-1/100")
    with store.transaction() as session:
        population = xor_population(session)
        ((agent, core),) = add_agents(session, population, [genotype])
    with store.read() as session:
        assert load_genotype(session, agent, "xor-1/100") == genotype
        row = session.get(Substrate, core)
        assert row.densities == [1, 1, 3] and row.link_form == "l2l_feedforward"
        sides = session.execute(
            select(SubstratePort.side, SubstratePort.geometry).where(SubstratePort.core_id == core)
        ).all()
        assert sorted(sides) == [("input", []), ("output", [])]
        assert check(session) == []


def test_recurrent_plastic_and_leo_cores_round_trip_through_rows_clone_and_check(store):
    """Issue 26's modes (jordan_recurrent + iterative, neuronself_recurrent + abcn, a LEO CEP)
    stored, loaded, cloned, checked and fingerprinted as any substrate core."""
    genotypes = [
        substrate_genotype(f"xor-1/{100 + i}", **m) for i, m in enumerate(MODE_SUBSTRATES.values())
    ]
    with store.transaction() as session:
        population = xor_population(session, size=1)
        made = add_agents(session, population, genotypes)
        clones = [
            clone_agent(session, agent, serial=200 + i, born_generation=1)
            for i, (agent, _) in enumerate(made)
        ]
    with store.read() as session:
        for (agent, core), clone, genotype in zip(made, clones, genotypes, strict=True):
            assert load_genotype(session, agent, genotype.label) == genotype
            assert load_genotype(session, clone, genotype.label) == genotype
            row = session.get(Substrate, core)
            assert (row.link_form, row.plasticity) == (
                genotype.substrate.link_form,
                genotype.substrate.plasticity,
            )
        assert check(session) == []
    assert [fingerprint_of(g) for g in genotypes] == [
        "substrate 1x1x3 jordan_recurrent iterative in=2 out=1 neurons=2 af=tanh",
        "substrate 1x1x3 neuronself_recurrent abcn in=2 out=5 neurons=6 af=tanh",
        "substrate 1x1x3 in=2 out=2 neurons=3 af=tanh",
    ]
    assert [g.actuators[0].name for g in genotypes] == [
        "delta_weight",
        "set_abcn",
        "weight_expression",
    ]


def test_the_substrate_checks_refuse_a_value_the_catalogue_lacks(store):
    """The CHECKs the migrations made hold the catalogue: every link form and plasticity is
    stored (a name added to the catalogue without a migration fails here), another value is
    refused by the database itself."""
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((_, core),) = add_agents(session, population, [substrate_genotype("a")])
    for column, values in (  # the catalogue's, last its default (the row stays valid)
        ("link_form", catalog.SUBSTRATE_LINK_FORMS[::-1]),
        ("plasticity", catalog.SUBSTRATE_PLASTICITY[::-1]),
    ):
        for value in values:
            with store.transaction() as session:
                session.execute(
                    text(f"UPDATE substrate SET {column} = :v WHERE core_id = :c"),
                    {"v": value, "c": core},
                )
        with pytest.raises(IntegrityError), store.transaction() as session:
            session.execute(
                text(f"UPDATE substrate SET {column} = 'hebbian' WHERE core_id = :c"), {"c": core}
            )


def test_a_downgrade_below_0010_is_refused_while_a_substrate_uses_its_values(store):
    """Its CHECKs could not hold the rows: refused in one line naming how many; nothing
    changes. Without such rows the downgrade runs, and the port rows survive it (SQLite
    rebuilds the substrate table) and the upgrade back."""
    from dxnn_db.analysis.downgrade import downgrade_loss
    from dxnn_db.errors import UserError

    plain = [substrate_genotype("a"), image_substrate("b")]
    with store.transaction() as session:
        population = xor_population(session, size=1)
        plain_made = add_agents(session, population, plain)
        (mode_made,) = add_agents(
            session, population, [substrate_genotype("c", plasticity="abcn")], first_serial=300
        )
    for attempt in (lambda: store.downgrade("0009"), lambda: downgrade_loss(store, "0009")):
        with pytest.raises(UserError) as refused:
            attempt()
        assert str(refused.value) == (
            "cannot downgrade below 0010: 1 substrate core(s) have a recurrent link form or "
            "plasticity, which 0009 does not know: `dxnn delete` their populations first "
            "(`dxnn export` keeps a copy of an agent)"
        )
        assert store.revision() == "0011"
    with store.transaction() as session:
        session.execute(Agent.__table__.delete().where(Agent.id == mode_made[0]))
    loss = downgrade_loss(store, "0009")
    assert (loss.before, loss.after, loss.rows) == ("0011", "0009", 0)
    store.downgrade("0009")
    with store.read() as session:
        assert _count(session, SubstratePort) == 4
        assert [
            load_genotype(session, a, g.label) for (a, _), g in zip(plain_made, plain, strict=True)
        ] == plain
    with pytest.raises(IntegrityError), store.transaction() as session:  # 0009's CHECK is back
        session.execute(text("UPDATE substrate SET plasticity = 'abcn'"))
    store.upgrade()
    with store.read() as session:
        assert _count(session, SubstratePort) == 4
        assert [
            load_genotype(session, a, g.label) for (a, _), g in zip(plain_made, plain, strict=True)
        ] == plain
        assert check(session) == []


def test_many_cores_load_in_the_same_queries_whatever_their_kinds(store):
    genotypes = [substrate_genotype(f"xor-1/{100 + i}") for i in range(3)] + [
        image_substrate("xor-1/103")
    ]
    with store.transaction() as session:
        population = xor_population(session, size=3)
        made = add_agents(session, population, genotypes)
        neural = session.scalars(select(Agent.id).where(Agent.serial < 3)).all()
    statements = []
    with store.engine.connect() as connection:
        event.listen(connection, "before_cursor_execute", lambda *a: statements.append(a[2]))
        labels = {agent: f"xor-1/{100 + i}" for i, (agent, _) in enumerate(made)}
        load_genotypes(connection, {made[0][0]: "xor-1/100"})  # the connection's first use
        statements.clear()
        load_genotypes(connection, {made[0][0]: "xor-1/100"})
        first = len(statements)
        statements.clear()
        one = load_genotypes(connection, labels | {a: "n" for a in neural})
        assert len(statements) == first == 8  # core, inputs, 4 element tables, ports, substrates
    with store.engine.connect() as connection:
        event.listen(connection, "before_cursor_execute", lambda *a: statements.append(a[2]))
        load_genotypes(connection, {neural[0]: "n"})
        statements.clear()
        load_genotypes(connection, {a: "n" for a in neural})
        assert len(statements) == 6  # neural cores only: no substrate query
    assert [one[agent][1] for agent, _ in made] == genotypes
    assert all(one[a][1].substrate is None and one[a][1].kind == "neural" for a in neural)
    assert one[made[3][0]][1].substrate.inputs[0].geometry == (11, 11)


def test_clone_copies_the_substrate_and_delete_removes_it(store):
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((parent, parent_core),) = add_agents(session, population, [image_substrate("x")])
        child = clone_agent(session, parent, serial=7, born_generation=1)
        assert load_genotype(session, child, "x") == load_genotype(session, parent, "x")
        assert (_count(session, Substrate), _count(session, SubstratePort)) == (2, 4)
        delete_genotype(session, child)
        assert (_count(session, Substrate), _count(session, SubstratePort)) == (1, 2)
        assert load_genotype(session, parent, "x") == image_substrate("x")


def test_batched_clone_and_delete_of_genotypes_keep_substrates_right(store):
    """The generational path: many offspring cloned in one statement per table, then pruned
    (retain_dead_genotypes = false) in one statement per table."""
    from dxnn_db.mutators.clone import clone_offspring

    with store.transaction() as session:
        population = xor_population(session, size=1)
        made = add_agents(session, population, [substrate_genotype("a"), image_substrate("b")])
        neural = session.scalars(select(Agent.id).where(Agent.serial == 0)).one()
        children = clone_offspring(
            session.connection(),
            population.id,
            [(10, made[0][0]), (11, made[1][0]), (12, neural)],
            1,
        )
        assert _count(session, Substrate) == 4
        kids = {serial: agent for serial, (agent, _) in children.items()}
        assert load_genotype(session, kids[11], "b") == image_substrate("b")
        assert load_genotype(session, kids[12], "n").substrate is None
        pruned = [made[0][0], kids[11]]
        session.execute(
            Agent.__table__.update()
            .where(Agent.id.in_(pruned))
            .values(status="dead", died_generation=1)
        )
        RunStorage.delete_genotypes(session.connection(), pruned)
        assert (_count(session, Substrate), _count(session, SubstratePort)) == (2, 4)
        assert check(session) == []


def test_deleting_a_core_or_a_population_removes_its_substrate(store):
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((_, core), (_, other)) = add_agents(
            session, population, [substrate_genotype("a"), substrate_genotype("b")]
        )
        session.execute(Core.__table__.delete().where(Core.id == core))  # the cascade alone
        assert _count(session, Substrate) == 1 and _count(session, SubstratePort) == 2
    deleted = delete_population(store, "xor-1")
    assert deleted.rows["substrate"] == 1 and deleted.rows["substrate_port"] == 2
    with store.read() as session:
        assert (_count(session, Substrate), _count(session, SubstratePort)) == (0, 0)


def test_the_fingerprint_and_agent_overview_know_the_core_type(store):
    substrate = substrate_genotype("a")
    same_cppn = dataclasses.replace(substrate, kind="neural", substrate=None)
    deeper = dataclasses.replace(
        substrate, substrate=dataclasses.replace(substrate.substrate, densities=(2, 1, 3))
    )
    prints = {fingerprint_of(g) for g in (substrate, same_cppn, deeper)}
    assert len(prints) == 3
    assert fingerprint_of(same_cppn) == "in=1 out=1 neurons=2 af=tanh"  # neural: as before
    assert fingerprint_of(substrate) == "substrate 1x1x3 in=1 out=1 neurons=2 af=tanh"
    with store.transaction() as session:
        population = xor_population(session, size=1)
        ((agent, _),) = add_agents(session, population, [substrate])
    with store.read() as session:
        rows = session.execute(
            text("SELECT serial, core_kind, fingerprint FROM agent_overview ORDER BY serial")
        ).all()
    assert [tuple(r) for r in rows] == [
        (0, "neural", rows[0].fingerprint),
        (100, "substrate", fingerprint_of(substrate)),
    ]
    assert not rows[0].fingerprint.startswith("substrate")


def test_a_downgrade_to_0008_counts_the_substrate_rows_it_would_drop(store):
    from dxnn_db.analysis.downgrade import downgrade_loss

    with store.transaction() as session:
        population = xor_population(session, size=1)
        add_agents(session, population, [image_substrate("a"), substrate_genotype("b")])
    loss = downgrade_loss(store, "0008")
    assert (loss.before, loss.after) == ("0011", "0008")
    assert loss.tables == {"substrate": 2, "substrate_port": 4} and loss.columns == {}
    assert loss.describe() == "2 substrate rows and 4 substrate_port rows"
    with store.read() as session:  # a dry run: nothing changed
        assert _count(session, SubstratePort) == 4
    store.downgrade("0008")
    with store.engine.connect() as connection:
        columns = connection.execute(text("SELECT * FROM agent_overview")).keys()
        assert "core_kind" not in columns and "mutation_count" in columns
    store.upgrade()


@settings(max_examples=25, deadline=None)
@given(st.lists(substrate_genotypes(max_neurons=3), min_size=1, max_size=3))
def test_any_substrate_cores_round_trip_through_their_rows(sqlite_store, genotypes):
    with sqlite_store.transaction() as session:
        population = xor_population(session, name=f"p-{uuid.uuid4().hex[:8]}", size=1)
        made = add_agents(session, population, genotypes)
    with sqlite_store.read() as session:
        loaded = load_genotypes(session.connection(), {a: "random/0" for a, _ in made})
    assert [loaded[agent][1] for agent, _ in made] == genotypes


def test_damaged_json_in_a_substrate_row_is_named(sqlite_store):
    import sqlite3

    from dxnn_db.store import damaged_json

    with sqlite_store.transaction() as session:
        population = xor_population(session, size=1)
        ((_, core),) = add_agents(session, population, [image_substrate("a")])
    assert damaged_json(sqlite_store) is None
    path = sqlite_store.engine.url.database
    with sqlite3.connect(path) as connection:
        connection.execute("UPDATE substrate_port SET geometry = '[11, 1' WHERE side = 'output'")
    connection.close()
    assert damaged_json(sqlite_store) == f"core {core}'s substrate_port's geometry"
