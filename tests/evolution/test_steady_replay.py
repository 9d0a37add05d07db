"""Replaying a stored steady-state run (evolution/replay.py, `dxnn replay --run`): it lives the
stored lives again, from a kept checkpoint or from the start, writes nothing, and a run going on
beside it ends as it would have alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image
from run_snapshot import world_snapshot
from sqlalchemy import select, text

from dxnn_db.cli.common import database_mode
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.replay import NOT_STORED, RUN_ENDED, Check, replay_run
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models import Base
from dxnn_db.models.world_storage import WorldStorage
from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.render import COLORS, Frame, RobotFrame, render_gif
from dxnn_db.store import READ, open_store

# A small, quick world (short lives, few agents) with short tuning phases, so that every stretch
# of the run has retirements, re-entries and newborns (seed 8 with DXNN2's one-layer seed network:
# from the paper's seed its first re-entry comes after the first checkpoint, too late for one test).
SETS = [
    "population_size=3",
    "scape.world={max_age = 400}",
    "base_max_mistakes=2",
    'seed_layers="dxnn2"',
]
BUDGET = 600  # kept checkpoints: the first after 500 evaluations, and the last


def _new(store, name: str, budget: int = BUDGET) -> str:
    config = resolve("flatland-food", sets=[*SETS, f"max_evaluations={budget}"])
    return new_population(store, "flatland-food", config, name=name, seed=8)[0]


def _rows(store, query: str, **params) -> list[tuple]:
    with store.read() as session:
        return [tuple(row) for row in session.execute(text(query), params)]


def _population_id(store, name: str) -> int:
    return _rows(store, "SELECT id FROM population WHERE name = :n", n=name)[0][0]


def _dump(url: str) -> dict[str, list[tuple]]:
    """Every row of every table, in primary-key order."""
    store = open_store(url)
    with store.read() as session:
        dump = {
            table.name: [
                tuple(row) for row in session.execute(select(table).order_by(*table.primary_key))
            ]
            for table in Base.metadata.sorted_tables
        }
    store.dispose()
    return dump


def test_a_replay_from_a_kept_checkpoint_lives_the_stored_lives(dxnn_inprocess, tmp_path):
    """The replay's lives are the stored ones, it ends in the run's last world, and the command
    draws such a stretch without changing a byte of the database (one test: one run to make)."""
    path = tmp_path / "runs.sqlite"
    url = f"sqlite:///{path}"
    store = open_store(url)
    make_driver(store, _new(store, "whole")).run()
    storage = WorldStorage(store, _population_id(store, "whole"))
    replay = replay_run(store, "whole", None, steps=10**6)  # default: the last kept before the end
    start = replay.start_evaluations
    assert 500 <= start < 600 and replay.at == BUDGET - 1
    assert replay.stopped == RUN_ENDED and replay.evaluations == BUDGET

    serial_of = dict(_rows(store, "SELECT id, serial FROM agent"))
    seen = [
        (serial_of[life["agent_id"]], life["fitness"], life["end_step"]) for life in replay.lives
    ]
    lives = _rows(
        store,
        "SELECT a.serial, l.fitness, l.end_step FROM life l JOIN agent a ON a.id = l.agent_id "
        "WHERE a.population_id = :p AND l.evaluation > :e ORDER BY l.evaluation",
        p=storage.population_id,
        e=start,
    )
    assert len(lives) == BUDGET - start and seen == lives
    assert replay.check() == Check(len(lives), len(lives), None)

    # The stretch crosses retirements whose replacements are newborns made after the
    # checkpoint (read back from their rows) that lived in it, and re-entries.
    retired, reentered = _rows(
        store,
        "SELECT count(*) FILTER (WHERE entered_at > :e), "
        "count(*) FILTER (WHERE left_reason = 'reentered' AND left_at > :e) "
        "FROM dead_pool WHERE population_id = :p",
        p=storage.population_id,
        e=start,
    )[0]
    newborns = {
        serial
        for (serial,) in _rows(
            store,
            "SELECT serial FROM agent WHERE population_id = :p AND born_generation > :e",
            p=storage.population_id,
            e=start,
        )
    }
    assert retired >= 3 and reentered >= 1
    lived = {serial for serial, _, _ in seen}
    alive = {robot.serial for robot in replay.world.robots()}  # at the end
    assert newborns & lived and newborns <= lived | alive

    # And it ends in the world the run ended in, to the last bit.
    final = storage.kept_checkpoint(BUDGET)
    assert final.evaluations == BUDGET
    assert json.loads(json.dumps(replay.world.state())) == final.state["world"]
    store.dispose()

    # The command, from a kept checkpoint and from the start.
    before, rows = path.read_bytes(), _dump(url)
    gif = tmp_path / "out.gif"
    result = dxnn_inprocess(
        "replay", "--run", "whole", "--at", "550", "--steps", "50", "-o", str(gif), "--db", url
    )
    assert result.returncode == 0, result.stderr
    store = open_store(url)
    kept = WorldStorage(store, _population_id(store, "whole")).kept_checkpoint(550).evaluations
    store.dispose()
    assert f"wrote 26 frames (50 steps of whole, from evaluation {kept} at step" in result.stdout
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames == 1 + 50 // 2
        colours = {c for _, c in image.convert("RGB").getcolors(1 << 16)}
    assert (40, 90, 220) in colours and (30, 160, 60) in colours  # prey blue, plants green
    # From the start, with rays and a frame every 5 steps.
    early = dxnn_inprocess(
        "replay", "--run", "whole", "--at", "0", "--steps", "20", "--every", "5", "--rays",
        "-o", str(gif), "--db", url,
    )  # fmt: skip
    assert early.returncode == 0, early.stderr
    assert "from evaluation 0 at step 0" in early.stdout
    with Image.open(gif) as image:
        assert image.n_frames == 5
    assert path.read_bytes() == before and _dump(url) == rows


def test_a_replay_beside_a_live_run_starts_where_it_did_and_disturbs_nothing(sqlite_store):
    """A run replayed (by the test hook) at its first checkpoint while it goes on ends as the
    same run alone. No kept checkpoint exists then: the replay starts a new world with the seed
    agents (born with other weights than their rows now hold: those are the best of a phase
    since) and steps until the next newborn the run has not made yet."""
    store = sqlite_store
    make_driver(store, _new(store, "alone", budget=150)).run()
    seen = {}

    def replay_meanwhile(event):
        if event["event"] == "checkpoint" and not seen:
            seen["at"] = event["evaluations"]
            seen["replay"] = replay_run(store, "live", None, steps=10**6)
            seen["check"] = seen["replay"].check()  # against what the run had stored then

    make_driver(store, _new(store, "live", budget=150), on_event=replay_meanwhile).run()
    replay = seen["replay"]
    assert replay.start_evaluations == 0 and replay.start_step == 0
    assert replay.stopped == NOT_STORED
    then = seen["check"]
    assert then.faithful and then.compared == seen["at"] and then.replayed >= seen["at"]
    assert replay.check() == Check(then.replayed, then.replayed, None)  # stored since
    seeds_retired, reentered = _rows(
        store,
        "SELECT count(*) FILTER (WHERE a.serial < 3 AND d.entered_at <= :e), "
        "count(*) FILTER (WHERE d.left_reason = 'reentered' AND d.left_at <= :e) "
        "FROM dead_pool d JOIN agent a ON a.id = d.agent_id WHERE a.population_id = :p",
        p=_population_id(store, "live"),
        e=replay.evaluations,
    )[0]
    assert seeds_retired >= 1 and reentered >= 1
    assert world_snapshot(store, "live") == world_snapshot(store, "alone")


def test_a_replay_on_postgresql_reads_only(postgres_url, dxnn_inprocess, tmp_path):
    store = open_store(postgres_url)
    make_driver(store, _new(store, "short", budget=100)).run()
    store.dispose()
    rows = _dump(postgres_url)
    gif = tmp_path / "pg.gif"
    result = dxnn_inprocess(
        "replay", "--run", "short", "--steps", "1000", "--every", "100", "-o", str(gif),
        "--db", postgres_url,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "from evaluation 0 at step 0" in result.stdout  # no kept checkpoint before the end
    assert "lives it replayed are the stored ones" in result.stdout
    with Image.open(gif) as image:
        assert image.n_frames == 11
    assert _dump(postgres_url) == rows


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A finished steady-state run of 20 evaluations, one not started, and a generational one."""
    url = f"sqlite:///{tmp_path_factory.mktemp('tiny') / 'tiny.sqlite'}"
    store = open_store(url)
    make_driver(store, _new(store, "done", budget=20)).run()
    _new(store, "new", budget=20)
    new_population(store, "xor", resolve("xor"), name="xor", seed=1)
    store.dispose()
    return url


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--run", "nobody"], "no population named 'nobody'"),
        (["--run", "xor"], "xor is a generational run (scape xor)"),
        (["--run", "done", "--at", "20"], "--at 20: done ended at 20 evaluations"),
        (["--run", "new", "--at", "5"], "--at 5 is beyond new, which has stored 0 evaluations"),
        (["--run", "done", "--at", "-1"], "--at -1: an evaluation count is 0 or more"),
        (["--run", "done", "--prey", "x.json"], "--run replays a stored run in its own world"),
        (["--run", "done", "--poison", "3"], "drop --poison"),
        (["--at", "10"], "give --run NAME too"),
    ],
)
def test_bad_input_is_one_line(tiny, dxnn_inprocess, tmp_path, arguments, message):
    result = dxnn_inprocess("replay", *arguments, "-o", str(tmp_path / "x.gif"), "--db", tiny)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "x.gif").exists()


class _Crash(Exception):
    pass


def test_a_crash_before_the_first_checkpoint_resumes_with_the_seeds_as_born(sqlite_store):
    """The start a replay shares with a resume: a seed that retired before the crash holds its
    best weights in its rows; the restart takes those it was born with from the run's seed."""
    make_driver(sqlite_store, _new(sqlite_store, "whole", budget=100)).run()

    def crash(event):
        assert event["event"] != "checkpoint"
        if event["event"] == "replacement" and event["evaluations"] >= 60:
            raise _Crash

    with pytest.raises(_Crash):
        make_driver(sqlite_store, _new(sqlite_store, "crashed", budget=100), on_event=crash).run()
    improved = _rows(
        sqlite_store,
        "SELECT count(*) FROM tuning t JOIN agent a ON a.id = t.agent_id "
        "WHERE a.population_id = :p AND a.serial < 3 AND t.best_evaluation > 1",
        p=_population_id(sqlite_store, "crashed"),
    )[0][0]
    assert improved >= 1  # its rows no longer hold the weights it was born with
    make_driver(sqlite_store, "crashed").run()
    assert world_snapshot(sqlite_store, "crashed") == world_snapshot(sqlite_store, "whole")


def test_a_robot_far_off_is_drawn_at_the_edge_and_does_not_shrink_the_map(tmp_path):
    """Late in a run a robot may wander thousands of units off and starve there: the map keeps
    its scale and shows the wanderer hollow at its edge."""

    def frame(*robots):
        return Frame(1, robots, ((50.0, 60.0),), (), 3.0, 3.0)

    home = RobotFrame("prey", 1, 400.0, 250.0, 0.0, 900.0, 10.0)
    wanderer = RobotFrame("prey", 2, 4405.0, 1379.0, 0.0, 610.0, 10.0)
    config = FlatlandConfig()
    sizes, images = [], []
    for robots in ((home,), (home, wanderer)):
        path = render_gif([frame(*robots)], tmp_path / f"{len(robots)}.gif", config=config)
        with Image.open(path) as image:
            sizes.append(image.size)
            images.append(image.convert("RGB"))
    assert sizes[0] == sizes[1]  # the spawn area at the same scale: 1000 px for 840 units
    corner = images[1].crop((sizes[1][0] - 40, 0, sizes[1][0], 40))
    assert COLORS["prey"] in {c for _, c in corner.getcolors(1 << 16)}  # the hollow wanderer
    assert COLORS["prey"] not in {
        c for _, c in images[0].crop((sizes[0][0] - 40, 0, sizes[0][0], 40)).getcolors(1 << 16)
    }


def test_the_command_opens_the_database_read_only():
    assert database_mode("replay") == READ


def test_a_replay_that_differs_from_the_stored_run_says_so(tiny, dxnn_inprocess, tmp_path):
    """A stored life that the replay does not live (as another pymunk might make it): the GIF
    is written, one line names the first evaluation that differs, exit status 3."""
    copy = tmp_path / "copy.sqlite"
    copy.write_bytes(Path(tiny.removeprefix("sqlite:///")).read_bytes())
    store = open_store(f"sqlite:///{copy}")
    with store.transaction() as session:
        session.execute(text("UPDATE life SET fitness = fitness + 1 WHERE evaluation = 7"))
    store.dispose()
    gif = tmp_path / "x.gif"
    result = dxnn_inprocess(
        "replay", "--run", "done", "--at", "0", "--steps", "100000", "--every", "1000",
        "-o", str(gif), "--db", f"sqlite:///{copy}",
    )  # fmt: skip
    assert result.returncode == 3, result.stdout + result.stderr
    assert "the replay differs from the stored run from evaluation 7 on" in result.stderr
    assert result.stderr.count("\n") == 1 and gif.is_file()
