"""Charts of runs as PNG files: fitness, size and diversity per generation (and per species of a
steady-state run), batches, operators; and the figure helpers every chart uses. Lineages and
family trees are analysis/trees.py's.

Every function takes plain data (lists of dicts or dataclasses, never a session) and writes one PNG
at 120 dpi. matplotlib is the optional `plot` extra: it is imported inside the functions, with the
Agg canvas and no pyplot (no global state, nothing to close), so importing this module stays cheap
and `require_plotting()` lets a command fail before it does any work.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import UserError

DPI = 120
X_AXES = {"evaluations": "evaluations (cumulative)", "generation": "generation"}
# Series this short get a marker per point (a single point is otherwise invisible).
MARKERS_UP_TO = 40


def require_plotting(what: str = "plotting") -> None:
    """Raise a UserError naming the extra when matplotlib or Pillow is not installed (looked up,
    not imported: a command checks this before doing any work)."""
    import importlib.util

    for module, name in (("matplotlib", "matplotlib"), ("PIL", "Pillow")):
        if importlib.util.find_spec(module) is None:
            raise UserError(f"{what} needs {name}: pip install 'dxnn_db[plot]'")


def warm_up() -> None:
    """Import what the first figure needs (about half a second), e.g. while a batch's last runs
    finish in other processes."""
    require_plotting()
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def new_figure(width: float, height: float, layout: str | None = None):
    """A matplotlib Figure on an Agg canvas (no pyplot: nothing global to switch or close)."""
    require_plotting()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path: str | Path) -> None:
    figure.savefig(path, dpi=DPI)


def _value(item: Any, key: str) -> Any:
    """A field of a dict or of a dataclass/ORM row, None when absent."""
    if isinstance(item, Mapping):
        return item.get(key)
    return getattr(item, key, None)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def _x_axis(series: Sequence[Any], x: str) -> tuple[list[float], str]:
    if x not in X_AXES:
        raise UserError(f"the x axis must be one of {', '.join(X_AXES)}, not {x!r}")
    return [_number(_value(s, x)) for s in series], X_AXES[x]


def _sorted(series: Sequence[Any]) -> list[Any]:
    return sorted(series, key=lambda s: _value(s, "generation") or 0)


def _style(axis, xlabel: str, ylabel: str, title: str, *, integer_x: bool = False) -> None:
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.grid(alpha=0.3)
    if integer_x:
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    elif xlabel.startswith("evaluations"):
        # 1,250,000 reads better than 1.25e6 for an evaluation count
        axis.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))


def _pad_single_x(axis, xs: Sequence[float]) -> None:
    """A series of one x value gets a sensible window instead of matplotlib's ±0.05."""
    finite = {x for x in xs if not math.isnan(x)}
    if len(finite) == 1:
        (x,) = finite
        half = max(1.0, abs(x) * 0.1)
        axis.set_xlim(x - half, x + half)


def _no_data(path: str | Path, title: str) -> None:
    figure = new_figure(8, 4.5)
    figure.text(0.5, 0.55, title, ha="center", fontsize=13)
    figure.text(0.5, 0.42, "no data recorded yet", ha="center", color="0.4")
    _save(figure, path)


def _per_generation_plot(
    series: Sequence[Any],
    path: str | Path,
    x: str,
    lines: list[tuple[str, str, dict]],
    ylabel: str,
    title: str,
    band: tuple[str, str, str] | None = None,
) -> None:
    """One line per (key, label, style) over the generations; `band` shades between two keys."""
    rows = _sorted(series)
    xs, xlabel = _x_axis(rows, x)  # validates x even when there is nothing to draw
    if not rows:
        _no_data(path, title)
        return
    marker = "o" if len(rows) <= MARKERS_UP_TO else None
    figure = new_figure(8, 4.5)
    axis = figure.add_subplot()
    if band:
        low, high, label = band
        axis.fill_between(
            xs,
            [_number(_value(r, low)) for r in rows],
            [_number(_value(r, high)) for r in rows],
            alpha=0.15,
            color="C0",
            linewidth=0,
            label=label,
        )
    for key, label, style in lines:
        values = [_number(_value(r, key)) for r in rows]
        axis.plot(xs, values, label=label, marker=marker, markersize=3, **style)
    _style(axis, xlabel, ylabel, title, integer_x=x == "generation")
    _pad_single_x(axis, xs)
    axis.legend(loc="best", fontsize=9)
    figure.tight_layout()
    _save(figure, path)


def fitness_plot(
    series: Sequence[Any], path: str | Path, x: str = "evaluations", *, title: str | None = None
) -> None:
    """Best and mean fitness per generation, the min-best range shaded."""
    _per_generation_plot(
        series,
        path,
        x,
        [
            ("best_fitness", "best", {"color": "C0", "linewidth": 2}),
            ("mean_fitness", "mean", {"color": "C1", "linewidth": 1.5}),
        ],
        "fitness",
        title or "Fitness per generation",
        band=("min_fitness", "best_fitness", "range (worst to best)"),
    )


def neurons_plot(
    series: Sequence[Any], path: str | Path, x: str = "evaluations", *, title: str | None = None
) -> None:
    """Mean neuron count of the population and the champion's neuron count per generation."""
    _per_generation_plot(
        series,
        path,
        x,
        [
            ("mean_neurons", "population mean", {"color": "C2", "linewidth": 2}),
            ("champion_neurons", "champion", {"color": "C3", "linewidth": 1.5}),
        ],
        "neurons",
        title or "Network size per generation",
    )


def diversity_plot(
    series: Sequence[Any], path: str | Path, x: str = "evaluations", *, title: str | None = None
) -> None:
    """Minimum Diversity per generation, under the population size that bounds it."""
    _per_generation_plot(
        series,
        path,
        x,
        [
            ("diversity", "Minimum Diversity", {"color": "C4", "linewidth": 2}),
            (
                "population_size",
                "population size (the most possible)",
                {"color": "0.5", "linewidth": 1, "linestyle": "--"},
            ),
        ],
        "distinct fingerprints",
        title or "Diversity per generation",
    )


# Steady-state runs: one colour per species, one line style per measure.
SPECIES_COLOURS = {"prey": "C0", "predator": "C3"}


def species_curves_plot(
    stats: Mapping[str, Sequence[Mapping[str, Any]]],
    path: str | Path,
    lines: Sequence[tuple[str, str, str]],
    ylabel: str,
    title: str,
    *,
    references: Mapping[str, float] | None = None,
) -> None:
    """A steady-state run's `world_stat` rows {species: rows} over evaluations: for each species
    (its colour) one line per (key, label, line style) of `lines`; `references` {label: y} adds
    grey dashed lines (e.g. the most a diversity can be)."""
    if not any(stats.values()):
        _no_data(path, title)
        return
    figure = new_figure(8, 4.5)
    axis = figure.add_subplot()
    for index, (species, rows) in enumerate(stats.items()):
        colour = SPECIES_COLOURS.get(species, f"C{index + 4}")
        xs = [_number(_value(r, "evaluations")) for r in rows]
        marker = "o" if len(rows) <= MARKERS_UP_TO else None
        for key, label, style in lines:
            values = [_number(_value(r, key)) for r in rows]
            axis.plot(
                xs,
                values,
                color=colour,
                linestyle=style,
                linewidth=2 if style == "-" else 1.4,
                marker=marker,
                markersize=3,
                label=f"{species}: {label}" if len(stats) > 1 or len(lines) > 1 else species,
            )
    for index, (name, y) in enumerate((references or {}).items()):
        axis.axhline(y, color="0.5", linewidth=1, linestyle=("--", ":")[index % 2], label=name)
    _style(axis, X_AXES["evaluations"], ylabel, title)
    _pad_single_x(
        axis, [_number(_value(r, "evaluations")) for rows in stats.values() for r in rows]
    )
    axis.legend(loc="best", fontsize=8)
    figure.tight_layout()
    _save(figure, path)


def lives_plot(
    lives: Mapping[str, Sequence[tuple[int, float]]],
    path: str | Path,
    *,
    window: int = 50,
    title: str = "Every life's fitness",
) -> None:
    """A steady-state run's lives {species: [(evaluation, fitness), …]}: a dot per life at the
    run's evaluation count it made, and the mean of the last `window` lives as a line."""
    if not any(lives.values()):
        _no_data(path, title)
        return
    figure = new_figure(8, 4.5)
    axis = figure.add_subplot()
    for index, (species, points) in enumerate(lives.items()):
        colour = SPECIES_COLOURS.get(species, f"C{index + 4}")
        xs = [float(e) for e, _ in points]
        ys = [float(f) for _, f in points]
        axis.scatter(
            xs, ys, s=5, color=colour, alpha=0.25, linewidths=0, label=f"{species}: a life"
        )
        running, total = [], 0.0
        for i, y in enumerate(ys):
            total += y - (ys[i - window] if i >= window else 0.0)
            running.append(total / min(i + 1, window))
        axis.plot(xs, running, color=colour, linewidth=2, label=f"{species}: mean of {window}")
    _style(axis, X_AXES["evaluations"], "fitness of the life", title)
    axis.legend(loc="best", fontsize=8)
    figure.tight_layout()
    _save(figure, path)


Curve = tuple[Sequence[float], Sequence[float], Sequence[float] | None, Sequence[float] | None]


def batch_curves_plot(
    curves: Mapping[str, Curve],
    path: str | Path,
    ylabel: str,
    title: str,
    *,
    xlabel: str = "evaluations",
    references: Mapping[str, float] | None = None,
) -> None:
    """One line per named curve {name: (x, mean, low, high)}, shaded between low and high.

    This is the paper's Figs 11-16: one line per version, the mean over its runs with a band
    (low/high may be None for no band). `references` {label: y} adds dashed horizontal lines
    (e.g. the most a diversity can be).
    """
    if not curves:
        _no_data(path, title)
        return
    figure = new_figure(8, 4.8)
    axis = figure.add_subplot()
    for index, (name, (xs, mean, low, high)) in enumerate(curves.items()):
        colour = f"C{index % 10}"
        if low is not None and high is not None:
            axis.fill_between(xs, low, high, color=colour, alpha=0.15, linewidth=0)
        marker = "o" if len(xs) <= MARKERS_UP_TO else None
        axis.plot(xs, mean, color=colour, linewidth=1.8, marker=marker, markersize=3, label=name)
    for index, (name, y) in enumerate((references or {}).items()):
        style = ("--", ":", "-.")[index % 3]
        axis.axhline(y, color="0.5", linewidth=1, linestyle=style, label=name)
    _style(axis, xlabel, ylabel, title, integer_x=xlabel == "generation")
    axis.legend(loc="best", fontsize=9)
    figure.tight_layout()
    _save(figure, path)


def diversity_by_generation_plot(
    curves: Mapping[tuple[int, tuple[str, ...]], Mapping[int, float]],
    activation_lists: Sequence[tuple[str, ...]],
    path: str | Path,
    *,
    title: str = "dpb-nv-damped: Minimum Diversity per generation (paper Figs 8-9)",
) -> None:
    """One panel per activation list, one line per population size (paper Figs 8-9).

    curves maps (population size, activation tuple) to {generation: mean diversity over runs}.
    """
    panels = max(1, len(activation_lists))
    figure = new_figure(max(5.5, 5.5 * panels), 4)
    axes = figure.subplots(1, panels, sharey=True, squeeze=False)[0]
    for axis, functions in zip(axes, activation_lists, strict=False):
        for (size, fs), curve in sorted(curves.items(), key=lambda item: item[0][0]):
            if tuple(fs) == tuple(functions):
                generations = sorted(curve)
                axis.plot(generations, [curve[g] for g in generations], label=f"population {size}")
        _style(
            axis,
            "generation",
            "",
            "activation functions {" + ", ".join(functions) + "}",
            integer_x=True,
        )
        if axis.get_legend_handles_labels()[0]:
            axis.legend()
    axes[0].set_ylabel("Minimum Diversity (mean over runs)")
    figure.suptitle(title)
    figure.tight_layout()
    _save(figure, path)


def operator_effects_plot(
    rows: Sequence[tuple[str, float, int]], path: str | Path, *, title: str | None = None
) -> None:
    """Horizontal bars: mean fitness change parent -> child per mutation operator, counts noted.

    rows are (operator, mean change, count); a row whose mean is None (no child was evaluated)
    is left out.
    """
    title = title or "Mean fitness change from parent to child, per mutation operator"
    measured = [row for row in rows if row[1] is not None and not math.isnan(row[1])]
    if not measured:
        _no_data(path, title)
        return
    ordered = sorted(measured, key=lambda row: row[1])
    names = [row[0] for row in ordered]
    changes = [float(row[1]) for row in ordered]
    figure = new_figure(8, max(3.0, 0.42 * len(ordered) + 1.4))
    axis = figure.add_subplot()
    colours = ["#2e86c1" if change >= 0 else "#c0392b" for change in changes]
    bars = axis.barh(names, changes, color=colours, height=0.6)
    axis.axvline(0, color="0.3", linewidth=0.8)
    span = max(abs(c) for c in changes) or 1.0
    for bar, change, (_, _, count) in zip(bars, changes, ordered, strict=True):
        # the count sits just outside the bar's end, on the side the bar grows
        offset = 0.02 * span if change >= 0 else -0.02 * span
        axis.text(
            change + offset,
            bar.get_y() + bar.get_height() / 2,
            f"n={count:,}",
            va="center",
            ha="left" if change >= 0 else "right",
            fontsize=8,
            color="0.25",
        )
    axis.set_xlim(
        -span * 1.3 if min(changes) < 0 else -span * 0.05,
        span * 1.3 if max(changes) > 0 else span * 0.05,
    )
    axis.set_xlabel("mean fitness change (child − parent)")
    axis.set_title(title)
    axis.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    _save(figure, path)
