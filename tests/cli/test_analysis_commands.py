"""`dxnn lineage`, `show --png/--svg/--dot`, `report` (looked at in a real headless browser) and
`export-phylogeny` (read back with the ALife standard's own converter), on one real XOR run."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import warnings
from pathlib import Path

import pytest
from PIL import Image
from sqlalchemy import select

import dxnn_db
from dxnn_db.analysis.queries import lineage
from dxnn_db.models import Agent, Mutation
from dxnn_db.models.convert import load_genotype
from dxnn_db.store import open_store

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SCREEN = (1200, 3000)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('analysis') / 'run.sqlite'}"
    result = dxnn_db.evolve("xor", db=url, name="xor-a", seed=7)
    store = open_store(url)
    yield store, url, result.champion.serial
    store.dispose()


def assert_png(path: Path, min_size: tuple[int, int] = (400, 200)) -> tuple[int, int]:
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] >= min_size[0] and image.size[1] >= min_size[1]
        darkest, lightest = image.convert("L").getextrema()
        assert darkest < 100 and lightest > 200  # something drawn on a light background
        return image.size


def test_lineage_prints_every_step_with_its_operators(run, dxnn_inprocess):
    store, url, champion = run
    result = dxnn_inprocess("lineage", "xor-a", "--db", url)
    assert result.returncode == 0, result.stderr
    with store.read() as session:
        agent = session.scalars(select(Agent).where(Agent.serial == champion)).one()
        chain = lineage(session, agent.id)
        operators = {
            a.id: [
                m.operator
                for m in session.scalars(
                    select(Mutation).where(Mutation.agent_id == a.id).order_by(Mutation.seq)
                )
            ]
            for a in chain
        }
    lines = result.stdout.splitlines()
    assert lines[0].startswith(f"lineage of xor-a/{champion}: {len(chain) - 1} ancestors")
    assert lines[1].split()[:3] == ["gen", "serial", "fitness"]
    rows = lines[2:]
    assert len(rows) == len(chain)
    for row, ancestor in zip(rows, chain, strict=True):
        cells = row.split()
        assert (int(cells[0]), int(cells[1])) == (ancestor.born_generation, ancestor.serial)
        for name in operators[ancestor.id]:
            assert name in row
    assert rows[0].endswith("(seed)")

    as_json = json.loads(dxnn_inprocess("lineage", "xor-a", "--db", url, "--format", "json").stdout)
    assert [s["serial"] for s in as_json] == [a.serial for a in chain]
    assert [s["operators"] for s in as_json] == [operators[a.id] for a in chain]


def test_lineage_draws_the_line_and_the_family_tree(run, dxnn_inprocess, tmp_path):
    _, url, _ = run
    line, tree = tmp_path / "line.png", tmp_path / "tree.png"
    result = dxnn_inprocess("lineage", "xor-a", "--png", str(line), "--db", url)
    assert result.returncode == 0 and f"wrote the lineage to {line}" in result.stdout
    assert_png(line)
    result = dxnn_inprocess("lineage", "xor-a", "--tree", "4", "--png", str(tree), "--db", url)
    assert result.returncode == 0 and "family tree of the last 4 generations" in result.stdout
    assert_png(tree)
    result = dxnn_inprocess("lineage", "xor-a", "--tree", "4", "--db", url)
    assert result.returncode == 2 and "--png" in result.stderr


def test_show_draws_png_and_svg_and_prints_dot(run, dxnn_inprocess, tmp_path):
    store, url, champion = run
    png, svg = tmp_path / "net.png", tmp_path / "net.svg"
    result = dxnn_inprocess("show", "xor-a", "--png", str(png), "--svg", str(svg), "--db", url)
    assert result.returncode == 0, result.stderr
    assert_png(png)
    assert "<svg" in svg.read_text()[:500]
    dot = dxnn_inprocess("show", f"xor-a/{champion}", "--dot", "--db", url)
    assert dot.returncode == 0 and dot.stdout.startswith(f'digraph "xor-a/{champion}" {{')
    with store.read() as session:
        agent = session.scalars(select(Agent).where(Agent.serial == champion)).one()
        genotype = load_genotype(session, agent.id)
    for neuron in genotype.neurons:
        assert f'"n{neuron.number}" [' in dot.stdout
    assert dot.stdout.rstrip().endswith("}")
    both = dxnn_inprocess("show", "xor-a", "--dot", "--tuples", "--db", url)
    assert both.returncode == 2 and both.stderr.count("\n") == 1


def test_report_writes_the_figures_and_one_self_contained_page(run, dxnn_inprocess, tmp_path):
    _, url, champion = run
    out = tmp_path / "report"
    result = dxnn_inprocess("report", "xor-a", "-o", str(out), "--db", url)
    assert result.returncode == 0, result.stderr
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == sorted(
        [
            *(f"{what}-{x}.png" for what in ("fitness", "neurons", "diversity")
              for x in ("evaluations", "generations")),
            "operators.png",
            "champion.png",
            "lineage.png",
            "family.png",
        ]
    )  # fmt: skip
    for name in pngs:
        assert_png(out / name)
    page = (out / "index.html").read_text()
    assert page.count('<img src="data:image/png;base64,') == len(pngs)
    assert not re.search(r"""(src|href)=["'](https?:|//|file:)""", page)  # nothing external
    assert f"xor-a/{champion}" in page and "population_size" in page and "solved" in page


def test_the_report_page_renders_in_a_headless_browser(run, dxnn_inprocess, tmp_path):
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("CI must screenshot the report: chromium is not installed")
        pytest.skip("chromium is not installed: the page is not screenshotted locally")
    _, url, _ = run
    out = tmp_path / "report"
    assert dxnn_inprocess("report", "xor-a", "-o", str(out), "--db", url).returncode == 0
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp_path / 'profile'}",
            f"--screenshot={shot}",
            f"--window-size={SCREEN[0]},{SCREEN[1]}",
            (out / "index.html").as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    with Image.open(shot) as image:
        assert image.format == "PNG" and image.size == SCREEN
        grey = image.convert("L")
        darkest, lightest = grey.getextrema()
        assert darkest < 60 and lightest > 240  # text and figures on the page's light ground
        # the header band is the page's dark blue, and the figures reach far down the page
        assert grey.getpixel((20, 20)) < 90
        lower = grey.crop((0, SCREEN[1] // 2, SCREEN[0], SCREEN[1])).getextrema()
        assert lower[0] < 100


def test_phylogeny_export_reads_back_with_the_standards_converter(run, dxnn_inprocess, tmp_path):
    store, url, _ = run
    path = tmp_path / "phylogeny.csv"
    result = dxnn_inprocess("export-phylogeny", "xor-a", "-o", str(path), "--db", url)
    assert result.returncode == 0, result.stderr
    with store.read() as session:
        agents = {a.serial: a for a in session.scalars(select(Agent))}
        parents = {a.id: a.serial for a in agents.values()}
    # the format's rules, as the standard words them
    with open(path, newline="") as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0]) == [
        "id",
        "ancestor_list",
        "origin_time",
        "destruction_time",
        "fitness",
        "neurons",
        "species",
    ]
    assert len(rows) == len(agents) and len({r["id"] for r in rows}) == len(rows)
    assert all(re.fullmatch(r"\[(0|[1-9][0-9]*)?\]", r["ancestor_list"]) for r in rows)
    assert "[NONE]" not in path.read_text() and "[none]" not in path.read_text()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the converter warns about optional back ends it lacks
        import alifedata_phyloinformatics_convert as apc
        import pandas as pd

        frame = pd.read_csv(path)
        trees = apc.alife_dataframe_to_dendropy_trees(frame, setattrs=["fitness", "species"])
    roots = [a for a in agents.values() if a.parent_id is None]
    assert len(trees) == len(roots)  # one tree per seed agent
    seen = {}
    for tree in trees:
        for node in tree.preorder_node_iter():
            seen[node.id] = None if node.parent_node is None else node.parent_node.id
            agent = agents[node.id]
            assert node.origin_time == agent.born_generation
            assert node.species == agent.fingerprint
            assert node.fitness == pytest.approx(agent.fitness)
    assert seen == {s: parents.get(a.parent_id) for s, a in agents.items()}
    alive = frame[frame["destruction_time"] == float("inf")]["id"].tolist()
    assert sorted(alive) == sorted(s for s, a in agents.items() if a.status == "alive")
    dead = frame[frame["destruction_time"] != float("inf")]
    assert all(
        row.destruction_time == agents[row.id].died_generation + 1 for row in dead.itertuples()
    )


def test_plotting_commands_fail_before_any_work_without_the_plot_extra(
    monkeypatch, dxnn_inprocess, tmp_path
):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "matplotlib" else real(name, *a),
    )
    database = tmp_path / "never.sqlite"
    url = f"sqlite:///{database}"
    for args in (
        ["report", "xor-a", "-o", str(tmp_path / "out")],
        ["lineage", "xor-a", "--png", str(tmp_path / "l.png")],
        ["show", "xor-a", "--png", str(tmp_path / "n.png")],
    ):
        result = dxnn_inprocess(*args, "--db", url)
        assert result.returncode == 2 and result.stderr.count("\n") == 1, args
        assert "pip install 'dxnn_db[plot]'" in result.stderr
    assert list(tmp_path.iterdir()) == []  # no database opened, no folder made
