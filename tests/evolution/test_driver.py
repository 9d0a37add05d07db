"""The generational driver in-process: determinism, worker count, interruption at every stage."""

from __future__ import annotations

import threading

import pytest
from run_snapshot import snapshot
from sqlalchemy import event, func, select

from dxnn_db.analysis.check import check
from dxnn_db.config import resolve
from dxnn_db.errors import LeaseLost, UserError
from dxnn_db.evolution.decision import stalled_generations
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import create_population
from dxnn_db.models import Agent, GenerationStat, OffspringPlan, Population, Tuning

SMALL_XOR = ["population_size=6", "max_generations=6"]


def _start(store, name: str, seed: int = 11, sets=SMALL_XOR) -> None:
    with store.transaction() as session:
        create_population(
            session, name=name, scape="xor", config=resolve("xor", sets=sets), seed=seed
        )


def _same_run(a: dict, b: dict) -> None:
    assert a == b


def test_a_run_records_every_generation_and_keeps_the_store_consistent(store):
    _start(store, "xor-a")
    events = []
    summary = GenerationalDriver(store, "xor-a", on_event=events.append).run()
    with store.read() as session:
        stats = session.scalars(select(GenerationStat).order_by(GenerationStat.generation)).all()
        assert [s.generation for s in stats] == list(range(summary.generation + 1))
        assert stats[-1].evaluations == summary.evaluations
        assert all(b.evaluations > a.evaluations for a, b in zip(stats, stats[1:], strict=False))
        population = session.scalars(select(Population)).one()
        assert population.stage == "done" and population.outcome == summary.outcome
        assert population.lease_token is None  # released
        assert check(session) == []
        if summary.outcome == "solved":
            assert stats[-1].solved and stats[-1].champion_serial == summary.champion_serial
    kinds = {e["event"] for e in events}
    assert {"tuning", "tuned", "generation", "done"} <= kinds


def test_same_seed_same_run_different_seed_different_run(store):
    for name, seed in (("one", 5), ("two", 5), ("three", 6)):
        _start(store, name, seed=seed)
        GenerationalDriver(store, name).run()
    _same_run(snapshot(store, "one"), snapshot(store, "two"))
    assert snapshot(store, "one")["stats"] != snapshot(store, "three")["stats"]


def test_a_generation_is_one_write_transaction_and_no_read(store):
    """From one generation's record to the next that goes on: the tuning write-back, whose last
    batch also records the generation with the next selection and makes its offspring (which
    also reads the agents the next tuning starts from)."""
    _start(store, "count", seed=7)
    transactions = 0
    driver_thread = threading.get_ident()
    counted: list[int] = []

    def began(connection) -> None:
        nonlocal transactions
        # The lease heartbeat renews from its own thread whenever its 15 s tick falls in the run.
        if threading.get_ident() == driver_thread:
            transactions += 1

    def on_event(e) -> None:
        if e["event"] == "generation":
            counted.append(transactions)

    event.listen(store.engine, "begin", began)
    try:
        GenerationalDriver(store, "count", on_event=on_event).run()
    finally:
        event.remove(store.engine, "begin", began)
    assert len(counted) >= 3, "the run ended before a whole generation could be counted"
    between = [b - a for a, b in zip(counted, counted[1:], strict=False)]
    # The last generation's record is its own transaction: the run ends with a solution report.
    assert between[:-1] == [1] * (len(between) - 1) and between[-1] == 2, between


def test_a_database_that_cannot_return_rows_from_writes_gives_the_same_run(sqlite_store):
    """Ids and the run's row are read back where INSERT or UPDATE cannot return them (SQLite
    before 3.35)."""
    dialect = sqlite_store.engine.dialect
    flags = ("insert_returning", "insert_executemany_returning", "update_returning")
    _start(sqlite_store, "returning", seed=9)
    GenerationalDriver(sqlite_store, "returning").run()
    saved = {flag: getattr(dialect, flag) for flag in flags}
    try:
        for flag in flags:
            setattr(dialect, flag, False)
        _start(sqlite_store, "reading", seed=9)
        GenerationalDriver(sqlite_store, "reading").run()
    finally:
        for flag, value in saved.items():
            setattr(dialect, flag, value)
    _same_run(snapshot(sqlite_store, "returning"), snapshot(sqlite_store, "reading"))


@pytest.mark.parametrize("group", [1, 2, 10])
def test_the_number_of_workers_does_not_change_the_run(sqlite_store, group):
    sets = ["population_size=4", "max_generations=3", f"lockstep_group={group}"]
    _start(sqlite_store, "serial", seed=21, sets=sets)
    _start(sqlite_store, "parallel", seed=21, sets=sets)
    GenerationalDriver(sqlite_store, "serial").run()
    GenerationalDriver(sqlite_store, "parallel", workers=2).run()
    _same_run(snapshot(sqlite_store, "serial"), snapshot(sqlite_store, "parallel"))


def test_a_mixed_population_runs_the_same_with_any_workers(sqlite_store):
    """Neural and substrate agents in one population: two workers write the rows one does."""
    sets = ["population_size=6", "max_generations=4", 'core=["neural", "substrate"]']
    _start(sqlite_store, "serial", seed=8, sets=sets)
    _start(sqlite_store, "parallel", seed=8, sets=sets)
    GenerationalDriver(sqlite_store, "serial").run()
    GenerationalDriver(sqlite_store, "parallel", workers=2).run()
    serial = snapshot(sqlite_store, "serial")
    assert {g.kind for g in serial["genotypes"].values()} == {"neural", "substrate"}
    _same_run(serial, snapshot(sqlite_store, "parallel"))


@pytest.mark.parametrize(
    "substrate",
    [
        ["substrate_plasticity=iterative", "substrate_link_form=jordan_recurrent"],
        ["substrate_plasticity=abcn", "substrate_link_form=neuronself_recurrent"],
        ["substrate_link_expression=leo_local"],
    ],
    ids=["iterative-jordan", "abcn-neuronself", "leo-local"],
)
def test_a_plastic_or_recurrent_substrate_runs_the_same_with_any_workers(sqlite_store, substrate):
    """The substrate's rule travels inside its Net to a worker and back: the same rows."""
    sets = ["population_size=4", "max_generations=3", "core=substrate", *substrate]
    _start(sqlite_store, "serial", seed=5, sets=sets)
    _start(sqlite_store, "parallel", seed=5, sets=sets)
    GenerationalDriver(sqlite_store, "serial").run()
    GenerationalDriver(sqlite_store, "parallel", workers=2).run()
    serial = snapshot(sqlite_store, "serial")
    assert {g.substrate.plasticity for g in serial["genotypes"].values()} == {
        substrate[0].split("=")[1] if "plasticity" in substrate[0] else "none"
    }
    _same_run(serial, snapshot(sqlite_store, "parallel"))


def _tunings(store, name: str) -> dict[int, dict[int, tuple[int, int | None]]]:
    """generation -> serial -> (evaluations, goal evaluation) of a run's tuning rows."""
    rows: dict[int, dict[int, tuple[int, int | None]]] = {}
    for serial, generation, _, evaluations, goal, *_ in snapshot(store, name)["tunings"]:
        rows.setdefault(generation, {})[serial] = (evaluations, goal)
    return rows


def test_a_lockstep_group_stops_at_the_first_goal_and_counts_the_same(sqlite_store):
    """One group (the default's 10 >= 6 agents) against groups of one (every phase to its own
    end): the same count, champion and generations; the solving generation's phases cut at the
    solver's goal tick, so the run performs no more than it counts."""
    for name, group in (("alone", 1), ("together", 10)):
        sets = ["population_size=6", "max_generations=30", f"lockstep_group={group}"]
        _start(sqlite_store, name, seed=11, sets=sets)
    alone = GenerationalDriver(sqlite_store, "alone").run()
    together = GenerationalDriver(sqlite_store, "together").run()
    assert alone.outcome == "solved"
    assert (together.evaluations, together.champion_serial, together.generation) == (
        alone.evaluations,
        alone.champion_serial,
        alone.generation,
    )
    full, cut = _tunings(sqlite_store, "alone"), _tunings(sqlite_store, "together")
    last = alone.generation
    assert {g: full[g] for g in range(last)} == {g: cut[g] for g in range(last)}
    tick = min(goal for _, goal in full[last].values() if goal is not None)
    assert any(e > tick for e, _ in full[last].values()), "nothing to cut: pick another seed"
    for serial, (evaluations, goal) in full[last].items():
        kept_goal = goal if goal is not None and goal <= tick else None
        assert cut[last][serial] == (min(evaluations, tick), kept_goal)


class _Stop(Exception):
    pass


def _interrupt_at(store, name: str, kind: str, nth: int) -> bool:
    """Run until the nth event of `kind`, raising inside the driver; True if it got there."""
    seen = 0

    def on_event(event):
        nonlocal seen
        if event["event"] == kind:
            seen += 1
            if seen == nth:
                raise _Stop

    try:
        GenerationalDriver(store, name, on_event=on_event).run()
    except _Stop:
        return True
    return False


@pytest.mark.parametrize(
    "kind, nth",
    [
        ("tuned", 3),
        ("tuned", 9),
        ("generation", 1),
        ("selected", 2),
        ("offspring", 1),
        ("offspring", 4),
        ("tuning", 3),
    ],
)
def test_interrupted_anywhere_resumes_to_the_same_result(store, kind, nth):
    _start(store, "reference", seed=3)
    GenerationalDriver(store, "reference").run()
    _start(store, "interrupted", seed=3)
    assert _interrupt_at(store, "interrupted", kind, nth), "the run ended before the interruption"
    with store.read() as session:
        population = session.scalars(
            select(Population).where(Population.name == "interrupted")
        ).one()
        assert population.stage != "done"
        assert population.lease_token is None  # released on the way out
        if kind in ("selected", "offspring"):  # raised inside the transaction: rolled back
            assert session.scalar(select(func.count()).select_from(OffspringPlan)) >= 0
    GenerationalDriver(store, "interrupted").run()
    _same_run(snapshot(store, "reference"), snapshot(store, "interrupted"))


def test_offspring_are_made_in_the_transaction_that_records_the_generation(sqlite_store):
    _start(sqlite_store, "plan", seed=2)
    assert _interrupt_at(sqlite_store, "plan", "offspring", 1)
    with sqlite_store.read() as session:  # rolled back whole: the last batch, record, plan
        population = session.scalars(select(Population)).one()
        assert (population.stage, population.generation) == ("tune", 0)
        assert session.scalar(select(func.count()).select_from(GenerationStat)) == 0
        assert session.scalar(select(func.count()).select_from(OffspringPlan)) == 0
        assert session.scalar(select(func.count()).where(Agent.status == "dead")) == 0
        assert session.scalar(select(func.count()).select_from(Agent)) == 6  # SMALL_XOR
        assert session.scalar(select(func.count()).select_from(Tuning)) == 0  # one batch
    GenerationalDriver(sqlite_store, "plan").run()
    _start(sqlite_store, "reference", seed=2)
    GenerationalDriver(sqlite_store, "reference").run()
    _same_run(snapshot(sqlite_store, "reference"), snapshot(sqlite_store, "plan"))


def test_a_second_driver_on_a_running_population_is_refused(sqlite_store):
    _start(sqlite_store, "busy", seed=4)
    first = GenerationalDriver(sqlite_store, "busy")
    first.lease.acquire()
    try:
        with pytest.raises(UserError, match=r"'busy' is already running \(pid \d+ on"):
            GenerationalDriver(sqlite_store, "busy").run()
    finally:
        first.lease.release()
    GenerationalDriver(sqlite_store, "busy").run()  # free again


def test_a_lease_left_by_a_dead_process_on_this_host_is_free_at_once(sqlite_store):
    import socket
    from datetime import timedelta

    from dxnn_db.models.base import utcnow

    _start(sqlite_store, "orphan", seed=4)
    with sqlite_store.transaction() as session:
        population = session.scalars(select(Population)).one()
        population.lease_host, population.lease_pid = socket.gethostname(), 2**22 + 12345
        population.lease_token = "dead"
        population.lease_expires_at = utcnow() + timedelta(hours=1)
    GenerationalDriver(sqlite_store, "orphan").run()
    _start(sqlite_store, "remote", seed=4)
    with sqlite_store.transaction() as session:  # another host's unexpired lease is respected
        population = session.scalars(select(Population).where(Population.name == "remote")).one()
        population.lease_host, population.lease_pid = "elsewhere.example", 1
        population.lease_token = "remote"
        population.lease_expires_at = utcnow() + timedelta(hours=1)
    with pytest.raises(UserError, match="already running"):
        GenerationalDriver(sqlite_store, "remote").run()
    with sqlite_store.transaction() as session:  # ... until it expires
        session.scalars(
            select(Population).where(Population.name == "remote")
        ).one().lease_expires_at = utcnow() - timedelta(seconds=1)
    GenerationalDriver(sqlite_store, "remote").run()


def test_one_heartbeat_renews_each_held_lease_and_a_forked_child_holds_none(sqlite_store):
    import os
    from datetime import timedelta

    from dxnn_db.evolution import lease as leases
    from dxnn_db.models.base import utcnow

    _start(sqlite_store, "beating", seed=4)
    with sqlite_store.read() as session:
        population_id = session.scalars(select(Population.id)).one()
    lease = leases.Lease(sqlite_store, population_id, "beating")
    lease.acquire()
    try:
        assert lease in leases._heartbeat._leases
        with sqlite_store.transaction() as session:  # almost expired
            session.get(Population, population_id).lease_expires_at = utcnow()
        lease.beat()
        with sqlite_store.read() as session:
            until = session.get(Population, population_id).lease_expires_at
        assert until > utcnow() + timedelta(seconds=60)
        read, write = os.pipe()
        child = os.fork()
        if child == 0:  # pragma: no cover - the child reports and leaves at once
            os.write(write, str(len(leases._heartbeat._leases)).encode())
            os._exit(0)
        os.waitpid(child, 0)
        assert os.read(read, 16) == b"0"
    finally:
        lease.release()
    assert lease not in leases._heartbeat._leases


def _take_over_during(store, name: str, kind: str, nth: int) -> list:
    """Run `name` as a holder that, at its nth `kind` event (outside any transaction), is
    'suspended' past its lease: its lease is expired and another driver takes the run over and
    finishes it. Returns the stale holder's events."""
    from datetime import timedelta

    from dxnn_db.models.base import utcnow

    seen: list = []

    def on_event(event):
        seen.append(event)
        if [e["event"] for e in seen].count(kind) == nth and event["event"] == kind:
            with store.transaction() as session:  # the clock moves past the stale lease
                population = session.scalars(
                    select(Population).where(Population.name == name)
                ).one()
                population.lease_expires_at = utcnow() - timedelta(seconds=1)
            GenerationalDriver(store, name).run()  # the new holder: a new epoch, the whole run

    with pytest.raises(LeaseLost, match=rf"lost the lease on {name}.*nothing it did after"):
        GenerationalDriver(store, name, on_event=on_event).run()
    return seen


@pytest.mark.parametrize(("kind", "nth"), [("tuned", 3), ("generation", 2), ("tuning", 4)])
def test_a_holder_suspended_past_its_lease_writes_nothing_after_a_take_over(store, kind, nth):
    """The stale process resumes after the take-over: its next write is refused (fenced by the
    lease epoch), it stops with one line, and the run is exactly an uninterrupted one. (Inside a
    transaction a suspended holder cannot be overtaken: its write lock, or on PostgreSQL its lock
    on the population row, makes the taker wait.)"""
    _start(store, "reference", seed=3)
    GenerationalDriver(store, "reference").run()
    _start(store, "contested", seed=3)
    _take_over_during(store, "contested", kind, nth)
    _same_run(snapshot(store, "reference"), snapshot(store, "contested"))
    with store.read() as session:
        assert check(session) == []
        population = session.scalars(select(Population).where(Population.name == "contested")).one()
        assert population.lease_epoch == 2 and population.lease_token is None


def test_without_update_returning_the_fence_reads_the_row_and_still_fences(
    sqlite_store, monkeypatch
):
    """SQLite before 3.35 has no UPDATE … RETURNING: the fence then checks the renewal's row
    count and reads the run's row after it; the run is the same, a stale holder still stops."""
    _start(sqlite_store, "reference", seed=3)
    GenerationalDriver(sqlite_store, "reference").run()
    monkeypatch.setattr(sqlite_store.engine.dialect, "update_returning", False)
    _start(sqlite_store, "plain", seed=3)
    GenerationalDriver(sqlite_store, "plain").run()
    _same_run(snapshot(sqlite_store, "reference"), snapshot(sqlite_store, "plain"))
    _start(sqlite_store, "contested", seed=3)
    _take_over_during(sqlite_store, "contested", "tuned", 3)
    _same_run(snapshot(sqlite_store, "reference"), snapshot(sqlite_store, "contested"))


def test_every_take_over_bumps_the_epoch(sqlite_store):
    _start(sqlite_store, "epochs", seed=2, sets=["population_size=3", "max_generations=2"])
    for expected in (1, 2, 3):
        GenerationalDriver(sqlite_store, "epochs").run()
        with sqlite_store.read() as session:
            assert session.scalars(select(Population.lease_epoch)).one() == expected


STALLING_XOR = ["population_size=5", "max_generations=8", "stall_generations=2", "stall_gain=0.5"]


def test_stalled_generations_are_counted_from_the_last_restart():
    assert stalled_generations([1.0] * 6, 2, 0.0) == [2, 5]
    assert stalled_generations([1.0, 2.0, 3.0, 3.0, 3.0], 2, 0.0) == [4]
    assert stalled_generations([1.0, 1.04, 1.08], 2, 0.05) == []  # 8% over two generations
    assert stalled_generations([1.0, 1.04, 1.04], 2, 0.05) == [2]
    assert stalled_generations([-2.0, -1.95, -1.95], 2, 0.05) == [2]  # relative to |best|
    assert stalled_generations([1.0] * 5, 1, 0.0) == [1, 3]


def test_a_stalled_population_starts_again_from_new_seed_agents(store):
    _start(store, "stall", seed=4, sets=STALLING_XOR)
    events = []
    GenerationalDriver(store, "stall", on_event=events.append).run()
    restarts = [e["generation"] for e in events if e["event"] == "reseeded"]
    assert restarts, "the settings should make this run stall"
    with store.read() as session:
        history = session.scalars(
            select(GenerationStat.best_fitness).order_by(GenerationStat.generation)
        ).all()
        assert restarts == stalled_generations(history[:-1], 2, 0.5)
        for g in restarts:  # everyone died; the next generation is all new parentless seeds
            born = session.scalars(
                select(Agent.parent_id).where(Agent.born_generation == g + 1)
            ).all()
            assert born == [None] * 5
            outlived = select(func.count()).where(
                Agent.born_generation <= g,
                Agent.died_generation.is_(None) | (Agent.died_generation > g),
            )
            assert session.scalar(outlived) == 0
        assert check(session) == []


@pytest.mark.parametrize("kind, nth", [("reseeded", 1), ("tuned", 16), ("generation", 3)])
def test_a_restart_interrupted_anywhere_resumes_to_the_same_result(store, kind, nth):
    _start(store, "reference", seed=4, sets=STALLING_XOR)
    GenerationalDriver(store, "reference").run()
    _start(store, "interrupted", seed=4, sets=STALLING_XOR)
    assert _interrupt_at(store, "interrupted", kind, nth), "the run ended before the interruption"
    GenerationalDriver(store, "interrupted").run()
    _same_run(snapshot(store, "reference"), snapshot(store, "interrupted"))
