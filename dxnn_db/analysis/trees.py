"""Charts of descent as PNG files: an agent's lineage (its ancestor line, oldest first) and the
family tree of a population's last generations.

Plain data in (lists of dicts or rows, never a session), one PNG out, with the figure helpers of
analysis/plots.py (the `plot` extra, imported inside the functions).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .plots import _no_data, _number, _pad_single_x, _save, _style, _value, new_figure

MAX_ANNOTATED_STEPS = 45  # a longer lineage annotates only its largest fitness changes
MAX_OPERATORS_SHOWN = 3


def _operator_note(operators: Sequence[str]) -> str:
    """'add_link×2, splice, +1 more': repeats counted, long lists cut."""
    counts: dict[str, int] = {}
    for name in operators:
        counts[name] = counts.get(name, 0) + 1
    shown = [f"{name}×{n}" if n > 1 else name for name, n in counts.items()]
    if len(shown) > MAX_OPERATORS_SHOWN:
        shown = [*shown[:MAX_OPERATORS_SHOWN], f"+{len(shown) - MAX_OPERATORS_SHOWN} more"]
    return ", ".join(shown)


def _spread_choice(xs: list[float], weights: list[float], most: int) -> list[int]:
    """Up to `most` indices, heaviest first, no two closer than 1/70 of the x span (so their
    rotated labels do not overprint)."""
    finite = [x for x in xs if not math.isnan(x)]
    gap = (max(finite) - min(finite)) / 70 if finite else 0.0
    chosen: list[int] = []
    for i in sorted(range(len(xs)), key=lambda i: -weights[i]):
        if len(chosen) >= most:
            break
        if all(abs(xs[i] - xs[j]) >= gap for j in chosen):
            chosen.append(i)
    return sorted(chosen)


def lineage_plot(
    steps: Sequence[Any],
    path: str | Path,
    *,
    title: str | None = None,
    x_label: str = "generation born",
) -> None:
    """An agent's ancestor line, oldest first: fitness and neurons by generation (x_label: what
    born_generation counts; a steady-state run's is its evaluations), operators noted.

    steps: dicts with serial, born_generation, fitness, neurons and operators (the operators that
    made that step's agent from the one before).
    """
    from matplotlib.ticker import MaxNLocator

    title = title or "Lineage of the agent: its ancestors, oldest first"
    if not steps:
        _no_data(path, title)
        return
    xs = [_number(_value(s, "born_generation")) for s in steps]
    fitness = [_number(_value(s, "fitness")) for s in steps]
    neurons = [_number(_value(s, "neurons")) for s in steps]
    notes = [_operator_note(list(_value(s, "operators") or ())) for s in steps]
    note_title = "operators that made each step's agent"
    if len(steps) <= 30:
        annotated = list(range(len(steps)))
    else:
        jumps = [
            abs(fitness[i] - fitness[i - 1]) if i and notes[i] else 0.0 for i in range(len(steps))
        ]
        jumps = [0.0 if math.isnan(j) else j for j in jumps]
        annotated = _spread_choice(xs, jumps, MAX_ANNOTATED_STEPS)
        note_title += f" (at the {len(annotated)} largest fitness changes)"
    font = 7.0 if len(annotated) <= 30 else 6.0
    longest = max((len(notes[i]) for i in annotated), default=0)
    strip = min(3.6, 0.35 + 0.47 * font * longest / 72)  # inches of rotated text
    heights = [2.6, 1.7, strip]
    figure = new_figure(max(8.0, min(14.0, 0.1 * len(steps) + 6)), sum(heights) + 1.3)
    fitness_axis, neurons_axis, note_axis = figure.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": heights}
    )
    marker = "o" if len(steps) <= 150 else None
    fitness_axis.plot(xs, fitness, color="C0", marker=marker, markersize=3.5, linewidth=1.5)
    neurons_axis.step(xs, neurons, where="post", color="C2", linewidth=1.5)
    if marker:
        neurons_axis.plot(xs, neurons, "o", color="C2", markersize=2.5)
    if len(steps) <= 30:
        for x, y, step in zip(xs, fitness, steps, strict=True):
            fitness_axis.annotate(
                f"#{_value(step, 'serial')}",
                (x, y),
                textcoords="offset points",
                xytext=(0, 6),
                ha="center",
                fontsize=7,
                color="0.35",
            )
    fitness_axis.set_ylabel("fitness")
    fitness_axis.set_title(title)
    neurons_axis.set_ylabel("neurons")
    neurons_axis.yaxis.set_major_locator(MaxNLocator(integer=True))
    if len(set(neurons)) == 1 and not math.isnan(neurons[0]):  # one size: whole-number ticks
        neurons_axis.set_ylim(neurons[0] - 1, neurons[0] + 1)
    for i in annotated:
        if notes[i]:
            note_axis.text(xs[i], 1.0, notes[i], rotation=90, ha="center", va="top", fontsize=font)
            for axis in (fitness_axis, neurons_axis):
                axis.axvline(xs[i], color="0.88", linewidth=0.6, zorder=0)
    note_axis.set_ylim(0, 1)
    note_axis.set_yticks([])
    for side in ("left", "right", "top"):
        note_axis.spines[side].set_visible(False)
    for axis in (fitness_axis, neurons_axis):
        axis.grid(alpha=0.3)
    _style(note_axis, x_label, "", "", integer_x=True)
    note_axis.set_title(note_title, fontsize=9, loc="left")
    note_axis.grid(False)
    _pad_single_x(note_axis, xs)
    figure.tight_layout()
    _save(figure, path)


def _tree_rows(agents: Sequence[Any]) -> dict[int, int]:
    """A row per agent, in depth-first order from the roots, so children sit under their parent."""
    by_serial = {_value(a, "serial"): a for a in agents}
    children: dict[Any, list[Any]] = {}
    roots = []
    for agent in agents:
        parent = _value(agent, "parent_serial")
        if parent in by_serial and parent != _value(agent, "serial"):
            children.setdefault(parent, []).append(_value(agent, "serial"))
        else:
            roots.append(_value(agent, "serial"))
    rows: dict[int, int] = {}

    def order_key(serial: int) -> tuple[int, int]:
        return (_value(by_serial[serial], "born_generation") or 0, serial)

    stack = sorted(roots, key=order_key, reverse=True)
    while stack:  # iterative: a lineage hundreds deep would exhaust Python's recursion limit
        serial = stack.pop()
        if serial in rows:
            continue
        rows[serial] = len(rows)
        stack.extend(sorted(children.get(serial, ()), key=order_key, reverse=True))
    for agent in agents:  # a parent cycle (corrupt data) leaves agents unreached: list them last
        rows.setdefault(_value(agent, "serial"), len(rows))
    return rows


def family_tree_plot(
    agents: Sequence[Any],
    path: str | Path,
    *,
    title: str | None = None,
    mark: tuple[int, str] | None = None,
) -> None:
    """The family tree of some generations: a life line per agent, parent -> child links.

    agents: dicts with serial, parent_serial (None, or outside the set, for a root),
    born_generation, died_generation (None while alive) and fitness (None if never evaluated).
    Lines are coloured by fitness; survivors end in a star. `mark` (serial, label), e.g. the
    champion: its life is ringed and labelled, and its line of descent within the tree drawn
    bold.
    """
    title = title or "Family tree"
    if not agents:
        _no_data(path, title)
        return
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    rows = _tree_rows(agents)
    by_serial = {_value(a, "serial"): a for a in agents}
    born = {s: float(_value(a, "born_generation") or 0) for s, a in by_serial.items()}
    died = {s: _value(a, "died_generation") for s, a in by_serial.items()}
    last = max([*born.values(), *(float(d) for d in died.values() if d is not None)])
    end = {s: last if d is None else float(d) for s, d in died.items()}  # survivors reach the end
    scores = [_value(a, "fitness") for a in agents if _value(a, "fitness") is not None]
    norm = Normalize(min(scores, default=0.0), max(scores, default=1.0))
    if norm.vmin == norm.vmax:
        norm = Normalize(norm.vmin - 0.5, norm.vmax + 0.5)
    cmap = colormaps["viridis"]

    def colour(agent):
        value = _value(agent, "fitness")
        return (0.75, 0.75, 0.75, 1.0) if value is None else cmap(norm(value))

    n = len(by_serial)
    height = max(4.0, min(26.0, 0.055 * n + 2.0))
    figure = new_figure(10, height, layout="constrained")  # places the title, legend, colour bar
    axis = figure.add_subplot()
    line_width = max(1.0, min(4.0, 300 / n))
    # Links: from the parent's line one generation before the child's birth (when selection chose
    # it), or the parent's own birth if later, to the child's birth.
    links = []
    for serial, agent in by_serial.items():
        parent = _value(agent, "parent_serial")
        if parent in by_serial and parent != serial:
            x0 = min(max(born[serial] - 1, born[parent]), end[parent])
            links.append([(x0, rows[parent]), (born[serial], rows[serial])])
    axis.add_collection(LineCollection(links, colors="0.6", linewidths=0.6, zorder=1))
    lives = [[(born[s], rows[s]), (max(end[s], born[s] + 0.15), rows[s])] for s in by_serial]
    axis.add_collection(
        LineCollection(
            lives,
            colors=[colour(a) for a in by_serial.values()],
            linewidths=line_width,
            capstyle="round",
            zorder=2,
        )
    )
    axis.scatter(
        [born[s] for s in by_serial],
        [rows[s] for s in by_serial],
        c=[colour(a) for a in by_serial.values()],
        s=line_width * 6,
        zorder=3,
        edgecolors="none",
    )
    survivors = [s for s, d in died.items() if d is None]
    axis.scatter(
        [end[s] + 0.25 for s in survivors],
        [rows[s] for s in survivors],
        marker="*",
        s=max(20, line_width * 18),
        color="#d35400",
        zorder=4,
    )
    marked = _mark_line(axis, mark, by_serial, born, end, rows, line_width)
    first = min(born.values())
    axis.set_xlim(first - 0.6, last + 0.8)
    axis.set_ylim(n, -1)  # the oldest roots at the top
    axis.set_yticks([])
    axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    axis.set_xlabel("generation")
    figure.suptitle(title)
    axis.grid(axis="x", alpha=0.3)
    colourbar = figure.colorbar(
        ScalarMappable(norm, cmap), ax=axis, pad=0.01, fraction=0.04, aspect=30, anchor=(0, 1)
    )
    colourbar.set_label("fitness")
    survivor = Line2D(
        [], [], marker="*", color="#d35400", linestyle="", markersize=9, label="alive at the end"
    )
    figure.legend(
        handles=[
            Line2D([], [], color=cmap(0.6), linewidth=3, label="life (birth to death)"),
            Line2D([], [], color="0.6", linewidth=0.8, label="parent → child"),
            survivor,
            *marked,
        ],
        loc="outside lower center",
        ncol=3 + len(marked),
        fontsize=8,
        frameon=False,
    )
    _save(figure, path)


MARK = "#c0392b"


def _mark_line(axis, mark, by_serial, born, end, rows, line_width) -> list:
    """Ring the marked agent's life and draw its ancestors' links within the tree in bold; the
    legend entries for it ([] when nothing is marked or it is not in the tree)."""
    from matplotlib.lines import Line2D

    if mark is None or mark[0] not in by_serial:
        return []
    serial, label = mark
    child, seen = serial, set()
    while child not in seen:
        seen.add(child)
        parent = _value(by_serial[child], "parent_serial")
        if parent not in by_serial or parent == child:
            break
        x0 = min(max(born[child] - 1, born[parent]), end[parent])
        axis.plot(
            [x0, born[child]], [rows[parent], rows[child]], color=MARK, linewidth=1.6, zorder=5
        )
        child = parent
    axis.plot(
        [born[serial], max(end[serial], born[serial] + 0.15)],
        [rows[serial]] * 2,
        color=MARK,
        linewidth=line_width + 2.5,
        zorder=1.5,
        solid_capstyle="round",
    )
    axis.scatter(
        [end[serial] + 0.25],
        [rows[serial]],
        s=max(90, line_width * 40),
        facecolors="none",
        edgecolors=MARK,
        linewidths=1.8,
        zorder=6,
    )
    axis.annotate(
        label,
        (end[serial] + 0.25, rows[serial]),
        xytext=(8, -8),
        textcoords="offset points",
        color=MARK,
        fontsize=9,
        fontweight="bold",
        zorder=7,
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": MARK, "alpha": 0.9},
    )
    return [
        Line2D(
            [],
            [],
            color=MARK,
            linewidth=1.6,
            marker="o",
            markerfacecolor="none",
            label=f"{label} and its line of descent",
        )
    ]
