"""Pictures of one genotype: a layered drawing (PNG/SVG/PDF through matplotlib) and DOT text.

`layout` (analysis/network_layout.py) is the pure part: a column per layer (sensors left, each
distinct neuron layer, actuators right), nodes ordered within their column to reduce crossings, and
every link as an Edge with its kind. `draw_network` paints a layout and `to_dot` writes the same
encodings as graphviz attributes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import UserError
from ..genotype import Genotype
from .network_layout import Edge, Layout, Node, crossings, layout

__all__ = ["crossings", "draw_network", "layout", "to_dot"]

FORMATS = ("png", "svg", "pdf")

POSITIVE = "#c0392b"  # red: positive weight
NEGATIVE = "#2471a3"  # blue: negative weight
OUTPUT = "#808b96"  # grey: neuron -> actuator (no weight)
MODULATORY_HALO = "#f7dc6f"
LEARNING_RING = "#1e8449"
SENSOR_FILL = "#eaf2f8"
ACTUATOR_FILL = "#fdebd0"

# Pastel fills per activation function, so a tag keeps its colour from drawing to drawing.
ACTIVATION_COLOURS = {
    "tanh": "#aed6f1",
    "sigmoid": "#a9dfbf",
    "sin": "#f9e79f",
    "cos": "#f5cba7",
    "gaussian": "#d7bde2",
    "linear": "#e5e7e9",
    "absolute": "#f5b7b1",
    "sqrt": "#a3e4d7",
    "log": "#fad7a0",
    "sgn": "#d5dbdb",
    "bin": "#abebc6",
    "trinary": "#e8daef",
    "multiquadric": "#f9ebea",
    "quadratic": "#d6eaf8",
    "mexican_hat": "#fcf3cf",
}
OTHER_ACTIVATION = "#ffffff"
SHORT_TAGS = {
    "sigmoid": "sigm",
    "gaussian": "gaus",
    "linear": "lin",
    "absolute": "abs",
    "trinary": "tri",
    "multiquadric": "mquad",
    "quadratic": "quad",
    "mexican_hat": "mexh",
    "hebbian": "hebb",
    "neuromodulation": "nmod",
}

# (matplotlib dashes, DOT style) per link kind; "output" is a neuron feeding an actuator.
LINE_STYLES = {
    "neuron": ("solid", "solid"),
    "single": ((0, (4, 2)), "dashed"),
    "block": ("solid", "bold"),
    "all": ((0, (6, 2, 1.5, 2)), "bold,dotted"),
    "output": ("solid", "solid"),
}
KIND_LABELS = {
    "neuron": "neuron → neuron",
    "single": "single: one element of a sensor's vector",
    "block": "block: a sensor's whole vector (×n weights)",
    "all": "all: several sensors' vectors (×n weights)",
    "output": "neuron → actuator (no weight)",
}


# ---------------------------------------------------------------------------------------------
# matplotlib drawing


def _format(path: Path, format: str | None) -> str:
    chosen = (format or path.suffix.lstrip(".")).lower()
    if chosen not in FORMATS:
        raise UserError(
            f"cannot draw {path.name!r} as {chosen or 'a file without a suffix'}: "
            "use a .png, .svg or .pdf name, or give the format"
        )
    return chosen


def _short(tag: str) -> str:
    return SHORT_TAGS.get(tag, tag[:5])


def _weight_cap(edges: list[Edge]) -> float:
    """|w| drawn at full width: the 95th percentile, so one huge weight does not thin the rest."""
    sizes = sorted(e.mean_abs for e in edges if e.weights)
    if not sizes:
        return 1.0
    return max(sizes[int(0.95 * (len(sizes) - 1))], 1e-9)


def _colour(edge: Edge) -> str:
    if edge.kind == "output":
        return OUTPUT
    return POSITIVE if edge.sign >= 0 else NEGATIVE


@dataclass(frozen=True)
class _Scale:
    """Sizes of one drawing: inches between columns/rows, node radius and fonts in points."""

    column_in: float
    row_in: float
    radius_pt: float
    font: float
    width_range: tuple[float, float]  # line widths (points) of the smallest and largest |w|
    detailed: bool  # neuron numbers, learning tags, arrowheads on straight links, ×n counts
    weight_labels: bool  # every link labelled with its weight


SMALL = _Scale(2.0, 0.8, 13.0, 7.0, (0.6, 3.2), detailed=True, weight_labels=False)
LARGE = _Scale(1.5, 0.3, 6.5, 4.5, (0.2, 1.3), detailed=False, weight_labels=False)
TALLEST_IN = 45.0  # taller columns pack their rows closer instead
# A network of more layers than fit this width is folded: its columns go into bands, left to
# right and one band under the other, as text wraps (a 19-layer network was 43 inches wide and
# 5 high, unreadable on any page). Folded columns sit closer.
WIDEST_IN = 14.0
FOLDED_COLUMN_IN = 1.5
BAND_GAP_ROWS = 2.0  # rows of space between two bands (for arcs and the next band's labels)


def _scale(genotype: Genotype, widest: int, edges: int) -> _Scale:
    neurons = len(genotype.neurons)
    if neurons <= 40 and edges <= 200:
        return replace(SMALL, weight_labels=neurons <= 12 and edges <= 30)
    shrink = min(1.0, TALLEST_IN / max(1.0, widest * LARGE.row_in))
    return replace(
        LARGE,
        row_in=LARGE.row_in * shrink,
        radius_pt=max(2.5, LARGE.radius_pt * shrink),
        font=max(3.0, LARGE.font * shrink),
    )


def draw_network(
    genotype: Genotype,
    path: str | Path,
    *,
    format: str | None = None,
    title: str | None = None,
) -> None:
    """Draw the genotype's network by layer to a PNG, SVG or PDF file (by suffix or `format`)."""
    from .plots import DPI, require_plotting

    require_plotting()  # before any work
    path = Path(path)
    chosen = _format(path, format)
    canvas = _Canvas(genotype, layout(genotype), title)
    canvas.draw_links()
    _draw_nodes(canvas.axis, genotype, canvas.nodes, canvas.scale)
    canvas.figure.savefig(path, format=chosen, dpi=DPI)


class _Canvas:
    """One drawing's figure, with an exact mapping of data units to inches (a column is
    scale.column_in wide, a row scale.row_in high), so sizes in points can be placed by hand."""

    MARGIN_IN = 1.7  # left and right: room for the sensors' and actuators' labels, at least
    TITLE_IN = 0.55
    PAD_ROWS = 1.0  # above and below the columns: room for loops and arcs

    def __init__(self, genotype: Genotype, lay: Layout, title: str | None):
        from .plots import new_figure

        self.genotype, self.edges = genotype, list(lay.edges)
        widest = max((len(c) for c in lay.columns), default=1)
        sc = self.scale = _scale(genotype, widest, len(self.edges))
        handles, handler_map = _legend_handles(genotype, self.edges, {e.kind for e in self.edges})
        legend_columns = 3 if sc.detailed else 4
        legend_in = 0.22 + 0.19 * math.ceil(len(handles) / legend_columns)
        margin = max(self.MARGIN_IN, _label_width_in(genotype, sc))
        columns = per_band = len(lay.columns)
        if (columns - 1) * sc.column_in + 2 * margin > WIDEST_IN:
            sc = self.scale = replace(sc, column_in=min(sc.column_in, FOLDED_COLUMN_IN))
            per_band = max(2, int((WIDEST_IN - 2 * margin) / sc.column_in) + 1)
        bands = math.ceil(columns / per_band)
        band_rows = max(widest - 1, 0) + BAND_GAP_ROWS
        self.nodes = _folded(lay.nodes, per_band, band_rows)
        axis_h = ((bands - 1) * band_rows + max(widest - 1, 0) + 2 * self.PAD_ROWS) * sc.row_in
        axis_w = (min(columns, per_band) - 1) * sc.column_in + 2 * margin
        width = max(axis_w, 7.5 if sc.detailed else 9.0)
        height = axis_h + self.TITLE_IN + legend_in
        self.figure = new_figure(width, height)
        self.axis = self.figure.add_axes((0, legend_in / height, 1, axis_h / height))
        self.axis.set_axis_off()
        side = (margin + (width - axis_w) / 2) / sc.column_in
        self.axis.set_xlim(-side, min(columns, per_band) - 1 + side)
        half = (widest - 1) / 2 + self.PAD_ROWS
        self.axis.set_ylim(-half - (bands - 1) * band_rows, half)
        for band in range(1, bands):  # a faint rule where the next band of layers starts
            y = (widest - 1) / 2 - band * band_rows + BAND_GAP_ROWS / 2
            self.axis.axhline(y, color="0.85", linewidth=0.8, linestyle=(0, (4, 4)), zorder=0)
        heading = title or (
            f"{genotype.label}{': the CPPN' if genotype.kind == 'substrate' else ''}: "
            f"{_plural(len(genotype.neurons), 'neuron')} in "
            f"{_plural(len(lay.layers), 'layer')}, "
            f"{_plural(sum(1 for e in self.edges if e.kind != 'output'), 'link')}"
            + (f" (layers in {bands} bands, read like text)" if bands > 1 else "")
        )
        self.figure.text(0.5, 1 - 0.3 / height, heading, ha="center", va="center", fontsize=11)
        self.figure.legend(
            handles=handles,
            loc="lower center",
            ncol=legend_columns,
            fontsize=7,
            frameon=False,
            bbox_to_anchor=(0.5, 0.05 / height),
            handlelength=3,
            handler_map=handler_map,
        )
        self.cap = _weight_cap(self.edges)
        # Large drawings put their straight links in three LineCollections (halo, line, tube
        # core): one FancyArrowPatch per link would take seconds for a few hundred links.
        self.batches: dict[str, list[tuple]] = {"halo": [], "line": [], "core": []}

    def offset(self, point: tuple[float, float], dx_pt: float, dy_pt: float):
        """The point moved by (dx_pt, dy_pt) points."""
        return (
            point[0] + dx_pt / 72 / self.scale.column_in,
            point[1] + dy_pt / 72 / self.scale.row_in,
        )

    def line_width(self, edge: Edge) -> float:
        low, high = self.scale.width_range
        if edge.kind == "output":
            return low + 0.3
        return low + (high - low) * min(edge.mean_abs / self.cap, 1.0)

    def start(self, edge: Edge) -> tuple[float, float]:
        node = self.nodes[edge.source]
        if node.kind == "sensor" and edge.kind == "single" and edge.sensor_index is not None:
            length = self.genotype.sensor(node.number).vector_length
            if length > 1:  # each element of the vector leaves from its own port on the box
                return node.x, node.y + 0.36 * (0.5 - edge.sensor_index / (length - 1))
        return node.x, node.y

    def shrinks(self, edge: Edge) -> tuple[float, float]:
        """Points to leave free at each end: a box's padding or a neuron's radius."""
        sensor = self.nodes[edge.source].kind == "sensor"
        actuator = self.nodes[edge.target].kind == "actuator"
        radius = self.scale.radius_pt + 1
        return (3.0 if sensor else radius), (3.0 if actuator else radius)

    def draw_links(self) -> None:
        for edge in self.edges:
            if edge.recurrent or self.scale.detailed:
                self.patch(edge)
            else:
                self.batch(edge)
        self.flush()

    def batch(self, edge: Edge) -> None:
        """A straight link without an arrowhead, queued for the line collections."""
        target = self.nodes[edge.target]
        (x1, y1), (x2, y2) = self.start(edge), (target.x, target.y)
        shrink_a, shrink_b = self.shrinks(edge)
        sc = self.scale
        length = math.hypot((x2 - x1) * sc.column_in, (y2 - y1) * sc.row_in) * 72 or 1.0
        ux, uy = (x2 - x1) * sc.column_in * 72 / length, (y2 - y1) * sc.row_in * 72 / length
        segment = (
            self.offset((x1, y1), ux * shrink_a, uy * shrink_a),
            self.offset((x2, y2), -ux * shrink_b, -uy * shrink_b),
        )
        lw, dashes = self.line_width(edge), LINE_STYLES[edge.kind][0]
        vector = edge.kind in ("block", "all")
        if edge.modulatory:
            self.batches["halo"].append((segment, MODULATORY_HALO, lw + 2.5, "solid"))
        self.batches["line"].append((segment, _colour(edge), lw + (1.0 if vector else 0), dashes))
        if vector:
            self.batches["core"].append((segment, "white", 0.4, dashes))

    def flush(self) -> None:
        from matplotlib.collections import LineCollection

        for name, alpha in (("halo", 0.9), ("line", 0.6), ("core", 0.9)):
            lines = self.batches[name]
            if lines:
                collection = LineCollection(
                    [segment for segment, *_ in lines],
                    colors=[colour for _, colour, _, _ in lines],
                    linewidths=[width for _, _, width, _ in lines],
                    linestyles=[dashes for *_, dashes in lines],
                    alpha=alpha,
                    zorder=1,
                )
                self.axis.add_collection(collection, autolim=False)

    def patch(self, edge: Edge) -> None:
        """A link as a FancyArrowPatch: an arc, a self-loop, or (small drawings) a straight
        arrow; with its weight label when the drawing shows those."""
        from matplotlib import patheffects
        from matplotlib.patches import FancyArrowPatch
        from matplotlib.path import Path as MplPath

        sc = self.scale
        colour, lw = _colour(edge), self.line_width(edge)
        arrow = {"arrowstyle": "-|>", "mutation_scale": max(4.0, sc.radius_pt * 0.55)}
        if edge.source == edge.target:  # self-loop: a teardrop above the node
            node = self.nodes[edge.source]

            def at(distance: float, degrees: float) -> tuple[float, float]:
                r = distance * sc.radius_pt
                angle = math.radians(degrees)
                return self.offset((node.x, node.y), r * math.cos(angle), r * math.sin(angle))

            verts = [at(1.0, 115), at(3.2, 125), at(3.2, 55), at(1.0, 65)]
            codes = [MplPath.MOVETO, MplPath.CURVE4, MplPath.CURVE4, MplPath.CURVE4]
            patch = FancyArrowPatch(path=MplPath(verts, codes), shrinkA=0, shrinkB=0, **arrow)
            label_at = at(2.9, 152)
        else:
            target = self.nodes[edge.target]
            (x1, y1), (x2, y2) = self.start(edge), (target.x, target.y)
            dx, dy = (x2 - x1) * sc.column_in, (y2 - y1) * sc.row_in  # inches
            rad = 0.0
            if edge.recurrent:
                # bulge at most ~0.3 of a column, however long the arc
                rad = min(0.5, 0.6 * sc.column_in / max(math.hypot(dx, dy), 1e-9))
                if x2 < x1 and (y1 + y2) < 0:
                    rad = -rad  # a backward arc bulges away from the middle, where most links run
            shrink_a, shrink_b = self.shrinks(edge)
            patch = FancyArrowPatch(
                (x1, y1),
                (x2, y2),
                connectionstyle=f"arc3,rad={rad}",
                shrinkA=shrink_a,
                shrinkB=shrink_b,
                **arrow,
            )
            # A straight link's label sits 40% along it, not at the middle, where the two links
            # of an X cross; an arc's sits on its peak: midpoint + rad/2 * (dy, -dx).
            t = 0.5 if edge.recurrent else 0.4
            label_at = self.offset(
                (x1 + t * (x2 - x1), y1 + t * (y2 - y1)), 36 * rad * dy, -36 * rad * dx
            )
        patch.set(
            color=colour,
            linewidth=lw,
            linestyle=LINE_STYLES[edge.kind][0],
            alpha=0.85 if sc.detailed else 0.6,
            zorder=1,
            path_effects=_effects(edge, colour, lw, sc.detailed, patheffects),
        )
        self.axis.add_artist(patch)  # not add_patch: its data-limit update is slow and unneeded
        text = _edge_text(edge, sc.weight_labels, sc.detailed)
        if text:
            self.axis.text(
                *label_at,
                text,
                fontsize=sc.font - 1,
                ha="center",
                va="center",
                color=colour,
                zorder=4,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
            )


def _folded(nodes: dict[str, Node], per_band: int, band_rows: float) -> dict[str, Node]:
    """The nodes with their columns folded into bands of `per_band` columns, each band
    `band_rows` rows below the one before (unchanged when they fit in one band)."""
    folded = {}
    for key, node in nodes.items():
        band, column = divmod(node.column, per_band)
        folded[key] = replace(node, x=float(column), y=node.y - band * band_rows)
    return folded


def _effects(edge: Edge, colour: str, lw: float, detailed: bool, patheffects) -> list | None:
    """Block and all links (a vector of weights) are drawn as a hollow tube; modulatory links
    get a yellow halo underneath."""
    effects = []
    if edge.modulatory:
        effects.append(
            patheffects.Stroke(
                linewidth=lw + (4.5 if detailed else 2.5), foreground=MODULATORY_HALO
            )
        )
    if edge.kind in ("block", "all"):
        effects.append(
            patheffects.Stroke(linewidth=lw + (2.0 if detailed else 1.0), foreground=colour)
        )
        effects.append(patheffects.Stroke(linewidth=0.8 if detailed else 0.4, foreground="white"))
    elif effects:
        effects.append(patheffects.Normal())
    return effects or None


def _edge_text(edge: Edge, weights: bool, detailed: bool) -> str:
    if edge.kind == "output" or not edge.weights:
        return ""
    count = len(edge.weights)
    if weights:
        if count == 1:
            return f"{edge.weights[0]:+.2f}"
        return f"×{count} |w|≈{edge.mean_abs:.2f}"
    return f"×{count}" if detailed and count > 1 else ""


def _port_font(sc: _Scale) -> float:
    return sc.font + (1 if sc.detailed else 1.5)


def _label_width_in(genotype: Genotype, sc: _Scale) -> float:
    """How far the widest sensor or actuator box reaches from its column (its first line
    measured in the drawing's font, plus the box's padding): a long CPP name such as
    cartesian_gaussed_coord_diffs needs more than MARGIN_IN."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    font, measure = FontProperties(size=_port_font(sc)), TextToPath()
    names = [f"{_role(genotype, True)}{s.name}" for s in genotype.sensors]
    names += [f"{_role(genotype, False)}{a.name}" for a in genotype.actuators]
    widest = max(
        (measure.get_text_width_height_descent(n, font, ismath=False)[0] for n in names),
        default=0.0,
    )
    return widest / 72 + 0.35  # points to inches; the box's padding and a little air


def _draw_nodes(axis, genotype: Genotype, nodes: dict[str, Node], sc: _Scale) -> None:
    rx = sc.radius_pt / 72 / sc.column_in  # the node radius in data units, per axis
    ry = sc.radius_pt / 72 / sc.row_in
    neurons = {n.number: n for n in genotype.neurons}
    keys = [k for k, n in nodes.items() if n.kind == "neuron"]
    genes = [neurons[nodes[k].number] for k in keys]
    xs = [nodes[k].x for k in keys]
    ys = [nodes[k].y for k in keys]
    learns = [g.learning != "none" for g in genes]
    axis.scatter(
        xs,
        ys,
        s=(2 * sc.radius_pt) ** 2,
        zorder=3,
        c=[ACTIVATION_COLOURS.get(g.activation, OTHER_ACTIVATION) for g in genes],
        edgecolors=[LEARNING_RING if learn else "#34495e" for learn in learns],
        linewidths=[max(1.2, sc.radius_pt * 0.2) if learn else 0.7 for learn in learns],
    )
    biased = [(x, y, g.bias) for x, y, g in zip(xs, ys, genes, strict=True) if g.bias is not None]
    if biased:
        axis.scatter(
            [x for x, _, _ in biased],
            [y - ry for _, y, _ in biased],
            marker="D",
            zorder=5,
            s=(sc.radius_pt * 0.75) ** 2,
            edgecolors="white",
            linewidths=0.5,
            c=[POSITIVE if b >= 0 else NEGATIVE for _, _, b in biased],
        )
    for x, y, gene in zip(xs, ys, genes, strict=True):
        tag = _short(gene.activation)
        if gene.learning != "none" and sc.detailed:  # the method's short tag under the AF's
            tag += "\n" + _short(gene.learning)
        axis.text(
            x,
            y,
            tag,
            fontsize=sc.font - (0.5 if "\n" in tag else 0),
            ha="center",
            va="center",
            zorder=6,
            linespacing=1.0,
        )
        if sc.detailed:
            axis.text(
                x - 1.05 * rx,
                y + 1.05 * ry,
                str(gene.number),
                fontsize=sc.font - 1,
                ha="right",
                va="bottom",
                color="0.35",
                zorder=6,
            )
    font = _port_font(sc)
    actuators = {a.number: a for a in genotype.actuators}
    for node in nodes.values():
        if node.kind == "neuron":
            continue
        sensor = node.kind == "sensor"
        gene = genotype.sensor(node.number) if sensor else actuators[node.number]
        axis.text(
            node.x,
            node.y,
            f"{_role(genotype, sensor)}{gene.name}\n{_plural(gene.vector_length, 'value')}",
            fontsize=font,
            ha="right" if sensor else "left",  # the box's edge is where the links meet it
            va="center",
            multialignment="center",
            zorder=6,
            bbox={
                "boxstyle": "round,pad=0.3",
                "fc": SENSOR_FILL if sensor else ACTUATOR_FILL,
                "ec": "#5d6d7e" if sensor else "#a04000",
            },
        )


def _role(genotype: Genotype, sensor: bool) -> str:
    """A substrate core's CPPN reads CPPs and feeds a CEP: its boxes say so."""
    if genotype.kind != "substrate":
        return ""
    return "CPP " if sensor else "CEP "


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


def _legend_handles(genotype: Genotype, edges: list[Edge], kinds: set[str]) -> tuple[list, dict]:
    """Legend entries for what this drawing shows, and the handler that draws the arc sample."""
    from matplotlib import patheffects
    from matplotlib.legend_handler import HandlerBase
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrowPatch

    class ArcHandler(HandlerBase):
        def create_artists(self, legend, handle, x, y, width, height, fontsize, transform):
            arc = FancyArrowPatch(
                (x + width, y + 0.2 * height),
                (x, y + 0.2 * height),
                transform=transform,
                connectionstyle="arc3,rad=0.45",
                arrowstyle="-|>",
                mutation_scale=7,
                color="0.2",
                linewidth=1.2,
            )
            return [arc]

    def line(label: str, **style):
        return Line2D([], [], label=label, **style)

    tube = [
        patheffects.Stroke(linewidth=3.4, foreground="0.2"),
        patheffects.Stroke(linewidth=0.8, foreground="white"),
    ]
    handles = [
        line(
            KIND_LABELS[kind],
            color=OUTPUT if kind == "output" else "0.2",
            linestyle=LINE_STYLES[kind][0],
            linewidth=1.4,
            path_effects=tube if kind in ("block", "all") else None,
        )
        for kind in ("neuron", "single", "block", "all", "output")
        if kind in kinds
    ]
    signs = {e.sign >= 0 for e in edges if e.weights}
    if True in signs:
        handles.append(line("positive weight (width ∝ |w|)", color=POSITIVE, linewidth=2.5))
    if False in signs:
        handles.append(line("negative weight (width ∝ |w|)", color=NEGATIVE, linewidth=2.5))
    handler_map = {}
    if any(e.recurrent for e in edges):
        arc = line("recurrent (source layer ≥ target's): arc")
        handles.append(arc)
        handler_map[arc] = ArcHandler()
    if any(e.modulatory for e in edges):
        halo = [patheffects.Stroke(linewidth=6, foreground=MODULATORY_HALO), patheffects.Normal()]
        handles.append(
            line("modulatory: yellow halo", color="0.2", linewidth=1.4, path_effects=halo)
        )
    if any(n.bias is not None for n in genotype.neurons):
        handles.append(
            line(
                "bias: diamond, colour = sign", marker="D", color="0.3", linestyle="", markersize=5
            )
        )
    methods = sorted({n.learning for n in genotype.neurons} - {"none"})
    if methods:
        names = ", ".join(f"{_short(m)} = {m}" if _short(m) != m else m for m in methods)
        handles.append(
            line(
                f"learns: green ring ({names})",
                marker="o",
                linestyle="",
                markersize=9,
                markerfacecolor="white",
                markeredgecolor=LEARNING_RING,
                markeredgewidth=2,
            )
        )
    for tag in sorted({n.activation for n in genotype.neurons}):
        handles.append(
            line(
                f"{_short(tag)} = {tag}" if _short(tag) != tag else tag,
                marker="o",
                linestyle="",
                markersize=9,
                markeredgecolor="#34495e",
                markerfacecolor=ACTIVATION_COLOURS.get(tag, OTHER_ACTIVATION),
            )
        )
    return handles, handler_map


# ---------------------------------------------------------------------------------------------
# graphviz


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _label(*lines: str) -> str:
    """A DOT label of several lines (graphviz reads a literal \\n as a centred line break)."""
    return '"' + "\\n".join(line.replace("\\", "\\\\").replace('"', '\\"') for line in lines) + '"'


def _attributes(**values: str) -> str:
    return "[" + ", ".join(f"{k}={v}" for k, v in values.items()) + "]"


def to_dot(genotype: Genotype) -> str:
    """The network as graphviz DOT text: left to right, one rank per layer, same encodings as the
    drawing (colour = weight sign, penwidth ~ |w|, dashed = single, bold = block, bold dotted =
    all, tee arrowhead = modulatory, recurrent links do not constrain the ranks)."""
    lay = layout(genotype, reduce_crossings=False)
    neurons = {n.number: n for n in genotype.neurons}
    lines = [
        f"digraph {_quote(genotype.label)} {{",
        "  rankdir=LR;",
        "  newrank=true;",
        "  nodesep=0.25;",
        '  node [fontname="Helvetica", fontsize=10];',
        '  edge [fontname="Helvetica", fontsize=8, arrowsize=0.7];',
    ]
    for key, node in lay.nodes.items():
        if node.kind == "sensor":
            gene = genotype.sensor(node.number)
            attributes = _attributes(
                shape="box",
                style='"rounded,filled"',
                fillcolor=_quote(SENSOR_FILL),
                label=_label(
                    _role(genotype, True) + gene.name,
                    _plural(gene.vector_length, "value"),
                ),
            )
        elif node.kind == "actuator":
            gene = next(a for a in genotype.actuators if a.number == node.number)
            attributes = _attributes(
                shape="box",
                style='"rounded,filled"',
                fillcolor=_quote(ACTUATOR_FILL),
                label=_label(
                    _role(genotype, False) + gene.name,
                    _plural(gene.vector_length, "value"),
                ),
            )
        else:
            gene = neurons[node.number]
            text = [f"#{gene.number}", gene.activation]
            if gene.learning != "none":
                text.append(gene.learning)
            if gene.bias is not None:
                text.append(f"bias {gene.bias:+.3g}")
            attributes = _attributes(
                shape="ellipse",
                style="filled",
                label=_label(*text),
                fillcolor=_quote(ACTIVATION_COLOURS.get(gene.activation, OTHER_ACTIVATION)),
                color=_quote(LEARNING_RING if gene.learning != "none" else "#34495e"),
                penwidth="2.5" if gene.learning != "none" else "1",
            )
        lines.append(f"  {_quote(key)} {attributes};")
    for column in lay.columns:
        if column:
            lines.append("  { rank=same; " + " ".join(f"{_quote(k)};" for k in column) + " }")
    # Invisible links between the columns' first nodes keep the columns in layer order even where
    # no real link joins two neighbouring columns.
    anchors = [column[0] for column in lay.columns if column]
    for a, b in zip(anchors, anchors[1:], strict=False):
        lines.append(f"  {_quote(a)} -> {_quote(b)} [style=invis];")
    cap = _weight_cap(list(lay.edges))
    for edge in lay.edges:
        values = {"color": _quote(_colour(edge)), "style": LINE_STYLES[edge.kind][1]}
        if edge.kind == "output":
            values["label"] = _quote(f"[{edge.position}]")
        else:
            values["penwidth"] = f"{0.6 + 2.4 * min(edge.mean_abs / cap, 1.0):.2f}"
            if len(edge.weights) == 1:
                weight = f"{edge.weights[0]:+.3g}"
            else:
                weight = f"×{len(edge.weights)} |w|≈{edge.mean_abs:.3g}"
            index = f"[{edge.sensor_index}] " if edge.kind == "single" else ""
            values["label"] = _quote(index + weight)
            values["tooltip"] = _quote(f"synapse {edge.synapse}: {edge.kind}")
        if edge.modulatory:
            values["arrowhead"] = "tee"
        if edge.recurrent:
            values["constraint"] = "false"
        lines.append(f"  {_quote(edge.source)} -> {_quote(edge.target)} {_attributes(**values)};")
    lines.append("}")
    return "\n".join(lines) + "\n"
