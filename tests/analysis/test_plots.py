"""Charts and the HTML report: each function on small, large and empty inputs writes a real file."""

from __future__ import annotations

import base64
import math
import random
import re
from dataclasses import dataclass
from pathlib import Path

import pytest
from PIL import Image

from dxnn_db.analysis import plots, trees
from dxnn_db.analysis.html_report import write_report
from dxnn_db.errors import UserError


def series(generations: int, seed: int = 0) -> list[dict]:
    rng = random.Random(seed)
    rows, evaluations, best, neurons = [], 0, 0.1, 3.0
    for generation in range(generations):
        evaluations += rng.randint(200, 900)
        best = min(1.0, best + rng.random() * 0.02)
        neurons += rng.random() * 0.4
        rows.append(
            {
                "generation": generation,
                "evaluations": evaluations,
                "best_fitness": best,
                "mean_fitness": best * 0.6,
                "min_fitness": best * 0.2,
                "mean_neurons": neurons,
                "champion_neurons": None if generation % 7 == 3 else round(neurons) + 1,
                "diversity": min(10, 1 + generation // 2),
                "population_size": 10,
            }
        )
    return rows


def assert_png(path: Path, min_width: int = 600, min_height: int = 300) -> tuple[int, int]:
    assert path.stat().st_size > 5_000
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] >= min_width and image.size[1] >= min_height
        dpi = image.info.get("dpi")
        assert dpi is not None and round(dpi[0]) == plots.DPI
        darkest, lightest = image.convert("L").getextrema()
        assert darkest < 100 and lightest > 200  # something drawn on a light background
        return image.size


@pytest.mark.parametrize("plot", [plots.fitness_plot, plots.neurons_plot, plots.diversity_plot])
@pytest.mark.parametrize(("x", "generations"), [("generation", 1), ("evaluations", 500)])
def test_per_generation_plots(plot, x, generations, tmp_path):
    path = tmp_path / "plot.png"
    plot(series(generations), path, x=x)
    assert_png(path)


def test_per_generation_plots_take_dataclasses_and_unsorted_rows(tmp_path):
    @dataclass
    class Stat:
        generation: int
        evaluations: int
        best_fitness: float
        mean_fitness: float
        min_fitness: float
        mean_neurons: float
        diversity: int
        population_size: int
        champion_neurons: int | None = None

    rows = [Stat(**{k: v for k, v in r.items()}) for r in reversed(series(12))]
    for plot in (plots.fitness_plot, plots.neurons_plot, plots.diversity_plot):
        plot(rows, tmp_path / f"{plot.__name__}.png", title="from dataclasses")
        assert_png(tmp_path / f"{plot.__name__}.png")


def test_empty_inputs_still_write_a_picture(tmp_path):
    for name, call in {
        "fitness": lambda p: plots.fitness_plot([], p),
        "batch": lambda p: plots.batch_curves_plot({}, p, "fitness", "nothing"),
        "operators": lambda p: plots.operator_effects_plot([], p),
        "lineage": lambda p: trees.lineage_plot([], p),
        "family": lambda p: trees.family_tree_plot([], p),
    }.items():
        call(tmp_path / f"{name}.png")
        assert_png(tmp_path / f"{name}.png")


def test_an_unknown_x_axis_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="evaluations, generation"):
        plots.fitness_plot(series(3), tmp_path / "x.png", x="seconds")
    with pytest.raises(UserError):
        plots.fitness_plot([], tmp_path / "x.png", x="seconds")


def test_batch_curves(tmp_path):
    xs = list(range(0, 5000, 100))
    curves = {}
    for version in range(4):
        mean = [1 - math.exp(-x / (1000 + 700 * version)) for x in xs]
        curves[f"version {version}"] = (xs, mean, [m - 0.1 for m in mean], [m + 0.1 for m in mean])
    curves["no band"] = (xs[:5], [0.5] * 5, None, None)
    path = tmp_path / "batch.png"
    plots.batch_curves_plot(curves, path, "fitness (mean over runs)", "DPB (paper Fig 11)")
    assert_png(path)


@pytest.mark.parametrize("lists", [[("tanh",)], [("tanh",), ("tanh", "sin", "gaussian")]])
def test_diversity_by_generation(lists, tmp_path):
    curves = {
        (size, functions): {g: min(size, 1 + g * size / 10) for g in range(12)}
        for size in (10, 20, 50)
        for functions in lists
    }
    path = tmp_path / "diversity.png"
    plots.diversity_by_generation_plot(curves, lists, path)
    width, _ = assert_png(path)
    assert width > 600 * len(lists)  # one panel per activation list


def test_operator_effects(tmp_path):
    rows = [("add_neuron", 0.03, 420), ("add_link", 0.01, 1011), ("splice", -0.02, 230)]
    path = tmp_path / "operators.png"
    plots.operator_effects_plot(rows, path)
    assert_png(path)
    plots.operator_effects_plot([("splice", -0.5, 3), ("unmeasured", None, 4)], path)
    assert_png(path)
    many = [(f"operator_{i}", (i - 10) / 100, i * 10) for i in range(20)]
    plots.operator_effects_plot(many, tmp_path / "many.png")
    _, height = assert_png(tmp_path / "many.png")
    assert height > 1000  # a bar per operator, never squeezed


def lineage(length: int) -> list[dict]:
    rng = random.Random(length)
    names = ["add_neuron", "add_link", "splice", "add_bias", "change_activation"]
    fitness, neurons, steps = 0.1, 3, []
    for i in range(length):
        fitness += rng.random() * 0.05 - 0.01
        neurons += rng.randint(0, 1)
        steps.append(
            {
                "serial": 7 * i,
                "born_generation": i * 2,
                "fitness": fitness,
                "neurons": neurons,
                "operators": [rng.choice(names) for _ in range(rng.randint(0, 9))] if i else [],
            }
        )
    return steps


@pytest.mark.parametrize("length", [1, 12, 400])
def test_lineage(length, tmp_path):
    path = tmp_path / "lineage.png"
    trees.lineage_plot(lineage(length), path)
    width, _ = assert_png(path)
    assert width <= 14 * plots.DPI + 1  # a long line does not make a kilometre-wide image


def test_operator_notes_count_repeats_and_truncate():
    assert trees._operator_note(["add_link", "splice", "add_link"]) == "add_link×2, splice"
    note = trees._operator_note(["a", "b", "c", "d", "e"])
    assert note == "a, b, c, +2 more"
    assert trees._operator_note([]) == ""


def family(generations: int, size: int, seed: int = 0) -> list[dict]:
    rng = random.Random(seed)
    agents = [
        {
            "serial": s,
            "parent_serial": None,
            "born_generation": 0,
            "died_generation": None,
            "fitness": rng.random(),
        }
        for s in range(size)
    ]
    alive = list(range(size))
    for generation in range(1, generations):
        alive.sort(key=lambda s: -agents[s]["fitness"])
        for dead in alive[size // 2 :]:
            agents[dead]["died_generation"] = generation
        alive = alive[: size // 2]
        for parent in list(alive):
            child = {
                "serial": len(agents),
                "parent_serial": parent,
                "born_generation": generation,
                "died_generation": None,
                "fitness": agents[parent]["fitness"] + rng.gauss(0, 0.1),
            }
            agents.append(child)
            alive.append(child["serial"])
    return agents


@pytest.mark.parametrize(("generations", "size"), [(1, 1), (4, 6), (15, 40)])
def test_family_tree(generations, size, tmp_path):
    agents = family(generations, size)
    path = tmp_path / "family.png"
    trees.family_tree_plot(agents, path)
    _, height = assert_png(path)
    if len(agents) >= 300:
        assert height > 2000  # rows grow with the number of agents


def _mark_pixels(path) -> int:
    """Pixels of the mark's red (#c0392b), which nothing else in a family tree uses."""
    import numpy as np
    from PIL import Image

    with Image.open(path) as image:
        rgb = np.asarray(image.convert("RGB")).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(np.sum((abs(r - 192) < 25) & (abs(g - 57) < 25) & (b < 70)))


def test_family_tree_marks_the_champion_and_its_line(tmp_path):
    agents = family(6, 8)
    champion = agents[-1]["serial"]
    plain, marked = tmp_path / "plain.png", tmp_path / "marked.png"
    trees.family_tree_plot(agents, plain)
    trees.family_tree_plot(agents, marked, mark=(champion, f"champion p/{champion}"))
    assert _mark_pixels(plain) == 0
    assert _mark_pixels(marked) > 300  # the ring, the label and the bold line of descent
    # an agent outside the tree marks nothing (no error)
    trees.family_tree_plot(agents, tmp_path / "none.png", mark=(10**6, "gone"))
    assert _mark_pixels(tmp_path / "none.png") == 0


def test_family_tree_rows_put_children_under_their_parent():
    agents = family(6, 8)
    rows = trees._tree_rows(agents)
    assert sorted(rows.values()) == list(range(len(agents)))
    for agent in agents:
        if agent["parent_serial"] is not None:
            assert rows[agent["serial"]] > rows[agent["parent_serial"]]
    # a parent outside the set (older generations cut off) makes a root; a cycle still gets rows
    cut = [dict(a, parent_serial=999) if a["parent_serial"] is None else a for a in agents]
    cycle = [
        {"serial": 1, "parent_serial": 2, "born_generation": 1, "fitness": None},
        {"serial": 2, "parent_serial": 1, "born_generation": 1, "fitness": None},
    ]
    assert len(trees._tree_rows(cut)) == len(agents)
    assert sorted(trees._tree_rows(cycle).values()) == [0, 1]


def test_family_tree_without_fitness(tmp_path):
    agents = [
        {
            "serial": 1,
            "parent_serial": None,
            "born_generation": 3,
            "died_generation": None,
            "fitness": None,
        },
        {
            "serial": 2,
            "parent_serial": 1,
            "born_generation": 4,
            "died_generation": 4,
            "fitness": None,
        },
    ]
    trees.family_tree_plot(agents, tmp_path / "family.png")
    assert_png(tmp_path / "family.png")


DATA_URI = re.compile(r'src="data:(image/[a-z+]+);base64,([A-Za-z0-9+/=]+)"')


def test_html_report_is_self_contained(tmp_path):
    fitness, drawing = tmp_path / "fitness.png", tmp_path / "net.svg"
    plots.fitness_plot(series(20), fitness)
    drawing.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="4" height="4"/>')
    page = write_report(
        tmp_path / "report" / "nested",
        title="dpb <run> 7",
        summary={"evaluations": 31234, "solved": True, "best": 0.987654321, "champion": None},
        config={
            "scape": "dpb",
            "tuning": {"strategy": "rim", "attempts": 50},
            "activations": ["tanh", "sin"],
            "note": "<script>alert(1)</script>",
        },
        images=[("Fitness & more", fitness), ("The champion", drawing)],
    )
    assert page == tmp_path / "report" / "nested" / "index.html"
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # no scripts, no external resources: everything is inline
    assert "<script" not in text
    assert "<link" not in text
    assert not re.search(r'(src|href)="(https?:|//|file:)', text)
    assert "&lt;script&gt;" in text and "dpb &lt;run&gt; 7" in text and "Fitness &amp; more" in text
    for key in ("tuning.strategy", "tuning.attempts", "activations", "evaluations", "solved"):
        assert f"<th>{key}</th>" in text
    assert "<td>tanh, sin</td>" in text and "<td>yes</td>" in text and "<td>0.987654</td>" in text
    images = DATA_URI.findall(text)
    assert [mime for mime, _ in images] == ["image/png", "image/svg+xml"]
    embedded = tmp_path / "embedded.png"
    embedded.write_bytes(base64.b64decode(images[0][1]))
    assert embedded.read_bytes() == fitness.read_bytes()
    assert text.count("<figure") == 2 and 'href="#figure-2"' in text


def test_html_report_without_images_or_config(tmp_path):
    page = write_report(tmp_path, title="empty", summary={}, config={}, images=[])
    text = page.read_text(encoding="utf-8")
    assert "nothing recorded" in text and "<figure" not in text


def test_html_report_names_a_missing_or_odd_image(tmp_path):
    with pytest.raises(UserError, match="missing.png"):
        write_report(
            tmp_path, title="t", summary={}, config={}, images=[("gone", tmp_path / "missing.png")]
        )
    odd = tmp_path / "figure.bmp"
    odd.write_bytes(b"BM")
    with pytest.raises(UserError, match="figure.bmp"):
        write_report(tmp_path, title="t", summary={}, config={}, images=[("odd", odd)])
