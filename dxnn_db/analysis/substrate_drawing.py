"""Pictures of a substrate core (docs/substrate.md, "Pictures"): its CPPN (the network drawing of
analysis/drawing.py), heat maps of the weights it decodes, and the output activation for a sample
input of two boxes when an input port is a 2-D field.

`draw_substrate` writes all of them, the CPPN at the given path and the others beside it
(`NAME-weights.png`, `NAME-activation.png`). The pictures come from the genotype alone: the
decode is the runtime's, the sample input a generic one (no scape is needed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..genotype import Genotype, PortGene, SubstrateGene
from .drawing import _format, draw_network

__all__ = [
    "SampleField",
    "decode",
    "draw_activation",
    "draw_plasticity",
    "draw_substrate",
    "draw_weights",
    "has_plane_input",
    "sample_field",
    "sample_output",
    "weights_over_time",
]

WEIGHT_MAP = "RdBu_r"  # negative blue, positive red, 0 white: the network drawing's colours
ACTIVATION_MAP = "viridis"
ANNOTATED_UP_TO = 150  # a link layer of at most this many weights has each written in its cell
MATRIX_PIXELS = 800  # a weight matrix wider than this is drawn as block means
CELL_MAPS = 5  # output cells whose incoming weights are drawn as maps of the pre layer


def sibling(path: Path, name: str) -> Path:
    """FILE.png -> FILE-name.png: where a picture that goes with FILE is written."""
    return path.with_name(f"{path.stem}-{name}{path.suffix}")


def draw_substrate(
    genotype: Genotype,
    path: str | Path,
    *,
    format: str | None = None,
    inputs: np.ndarray | None = None,
) -> list[Path]:
    """Draw a substrate agent: its CPPN to `path`, its decoded weights beside it, when an input
    port has a 2-D geometry its output for a sample input, and for a plastic substrate its
    weights as they change over `inputs` (`draw_plasticity`). Returns the files written."""
    path = Path(path)
    draw_network(genotype, path, format=format)
    written = [path]
    weights_path = sibling(path, "weights")
    net, weights = decode(genotype)
    draw_weights(genotype, weights_path, format=format, weights=weights)
    written.append(weights_path)
    activation_path = sibling(path, "activation")
    if draw_activation(genotype, activation_path, format=format, net=net):
        written.append(activation_path)
    if _substrate(genotype).plasticity != "none":
        plasticity_path = sibling(path, "plasticity")
        draw_plasticity(genotype, plasticity_path, inputs, format=format, net=net)
        written.append(plasticity_path)
    return written


# ---------------------------------------------------------------------------------------------
# the decoded weights


def has_plane_input(genotype: Genotype) -> bool:
    """Whether an input port is a 2-D field (then `draw_activation` has a picture to draw)."""
    return _first_plane(_substrate(genotype).inputs) is not None


def decode(genotype: Genotype):
    """The agent's network and its per-link-layer feed-forward weights as decoded before a run
    (a recurrent link form's other links are in the Net; an iterative substrate's start at 0)."""
    from ..runtime.phenotype import compile_genotype
    from ..runtime.substrate import as_net, layer_weights, layout

    substrate = _substrate(genotype)
    phenotype = compile_genotype(genotype)
    layers = layout(substrate)
    weights = layer_weights(substrate, phenotype.net, phenotype.cpps, layers, cep=phenotype.cep)
    if substrate.link_form != "l2l_feedforward" or substrate.plasticity != "none":
        return phenotype.agent_net, weights
    net = as_net(tuple(len(layer) for layer in layers), weights, substrate.weight_saturation)
    return net, weights


def _substrate(genotype: Genotype) -> SubstrateGene:
    if genotype.substrate is None:
        raise ValueError(f"agent {genotype.label} is a {genotype.kind} core, not a substrate")
    return genotype.substrate


@dataclass(frozen=True)
class _Layer:
    """One layer of neurodes as drawn: its name and, when it is one 2-D plane, (rows, columns)
    with neurode k at row k // columns, column k % columns."""

    name: str
    size: int
    plane: tuple[int, int] | None

    @property
    def short(self) -> str:
        """The name without its shape: "input sheet", "hidden layer 2"."""
        return self.name.split(" (")[0]

    @property
    def called(self) -> str:
        """As a sentence names it: "the input sheet", "hidden layer 2"."""
        return self.short if self.short.startswith("hidden") else f"the {self.short}"


def _sheet(side: str, ports: tuple[PortGene, ...]) -> _Layer:
    size = sum(p.vector_length for p in ports)
    if len(ports) == 1:
        port = ports[0]
        shape = "×".join(str(r) for r in port.geometry) if port.geometry else str(size)
        plane = (port.geometry[1], port.geometry[0]) if len(port.geometry) == 2 else None
        return _Layer(f"{side} sheet ({port.name}, {shape})", size, plane)
    return _Layer(f"{side} sheet ({len(ports)} ports, {size})", size, None)


def _layers(substrate: SubstrateGene) -> list[_Layer]:
    hidden = substrate.hidden
    plane = (hidden[0], hidden[1]) if len(hidden) == 2 else None
    shape = "×".join(str(r) for r in hidden)
    return [
        _sheet("input", substrate.inputs),
        *(
            _Layer(f"hidden layer {h} ({shape})", math.prod(hidden), plane)
            for h in range(1, substrate.depth + 1)
        ),
        _sheet("output", substrate.outputs),
    ]


def _cells(plane: tuple[int, int], count: int) -> list[int]:
    """A few neurodes spread over a plane: its centre and the centres of its quarters."""
    rows, columns = plane
    spots = [(0.5, 0.5), (0.25, 0.25), (0.25, 0.75), (0.75, 0.25), (0.75, 0.75)][:count]
    cells = []
    for fy, fx in spots:
        k = round(fy * (rows - 1)) * columns + round(fx * (columns - 1))
        if k not in cells:
            cells.append(k)
    return cells


def _pooled(w: np.ndarray) -> tuple[np.ndarray, int]:
    """The matrix as drawn: a 55×55 substrate's 3,025 × 3,025 weights would cost matplotlib a
    gigabyte for a picture some 500 pixels wide, so a matrix wider than MATRIX_PIXELS is drawn
    as the means of k × k blocks (the last blocks of a side may be partial)."""
    block = math.ceil(max(w.shape) / MATRIX_PIXELS)
    if block <= 1:
        return w, 1
    rows, columns = (math.ceil(n / block) * block for n in w.shape)
    padded = np.full((rows, columns), np.nan)
    padded[: w.shape[0], : w.shape[1]] = w
    blocks = padded.reshape(rows // block, block, columns // block, block)
    counts = np.sum(~np.isnan(blocks), axis=(1, 3))
    return np.nansum(blocks, axis=(1, 3)) / counts, block


def _colour_limit(substrate: SubstrateGene, weights: list[np.ndarray]) -> float:
    """The colour scale's ±limit: the largest weight the mapping can give, so pictures of two
    agents with the same mapping compare (or the largest weight present, if that is larger)."""
    present = max((float(np.abs(w).max()) for w in weights if w.size), default=0.0)
    return max(min(substrate.weight_scale, substrate.weight_saturation), present, 1e-9)


def draw_weights(
    genotype: Genotype,
    path: str | Path,
    *,
    format: str | None = None,
    weights: list[np.ndarray] | None = None,
) -> None:
    """Heat maps of the decoded weights: per link layer its (post, pre) matrix and, where both
    layers are 2-D planes, the incoming weights of a few post neurodes as maps of the pre plane."""
    from .plots import DPI, new_figure

    path = Path(path)
    chosen = _format(path, format)
    substrate = _substrate(genotype)
    if weights is None:
        _, weights = decode(genotype)
    layers = _layers(substrate)
    links = list(zip(layers[:-1], layers[1:], weights, strict=True))
    mapped = [(pre, post, w) for pre, post, w in links if pre.plane and post.plane]
    limit = _colour_limit(substrate, weights)
    width = max(4.2 * len(links), 3.0 * CELL_MAPS if mapped else 0, 7.0)
    height = 1.15 + 4.4 + 3.1 * len(mapped)
    figure = new_figure(width, height)
    ratios = [4.4] + [3.1] * len(mapped)
    grid = figure.add_gridspec(
        1 + len(mapped),
        1,
        height_ratios=ratios,
        top=1 - 1.0 / height,
        bottom=0.55 / height,
        hspace=0.45,
    )
    figure.suptitle(
        f"{genotype.label}: the substrate's weights, decoded from its CPPN "
        f"(threshold {substrate.weight_threshold:g}, scale {substrate.weight_scale:g})",
        fontsize=11,
    )
    image = None
    top = grid[0].subgridspec(1, len(links), wspace=0.55)
    for k, (pre, post, w) in enumerate(links):
        axis = figure.add_subplot(top[0, k])
        square = 0.25 <= w.shape[0] / max(w.shape[1], 1) <= 4
        shown, block = _pooled(w)
        image = axis.imshow(
            shown,
            cmap=WEIGHT_MAP,
            vmin=-limit,
            vmax=limit,
            interpolation="nearest",
            aspect="equal" if square else "auto",
            extent=(-0.5, w.shape[1] - 0.5, w.shape[0] - 0.5, -0.5),
        )
        if w.size <= ANNOTATED_UP_TO:  # a small matrix: every weight written in its cell
            for (j, i), value in np.ndenumerate(w):
                dark = abs(value) > 0.6 * limit
                axis.text(
                    i,
                    j,
                    f"{value:+.2f}",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if dark else "black",
                )
        _integer_ticks(axis)
        if w.shape[0] <= 12:
            axis.set_yticks(range(w.shape[0]))
        if w.shape[1] <= 12:
            axis.set_xticks(range(w.shape[1]))
        nonzero = np.count_nonzero(w) / max(w.size, 1)
        axis.set_title(
            f"{pre.name} →\n{post.name}: {w.size:,} links, {nonzero:.0%} non-zero"
            + (f"\n(each pixel the mean of a {block}×{block} block)" if block > 1 else ""),
            fontsize=8,
        )
        axis.set_xlabel(f"pre neurode (of {pre.size})", fontsize=8)
        axis.set_ylabel(f"post neurode (of {post.size})", fontsize=8)
        axis.tick_params(labelsize=7)
    # One colour bar beside the last matrix; the other matrices and the cell maps share it.
    bar = axis.inset_axes((1.04, 0.0, 0.05, 1.0))
    figure.colorbar(image, cax=bar, label="weight")
    for row, (pre, post, w) in enumerate(mapped, start=1):
        cells = _cells(post.plane, CELL_MAPS)
        sub = grid[row].subgridspec(1, CELL_MAPS, wspace=0.35, hspace=0.0)
        heading = figure.add_subplot(grid[row], frameon=False)
        heading.set_axis_off()
        heading.set_title(
            f"the incoming weights of {len(cells)} cells of {post.called}, "
            f"as maps of {pre.called} (the colour scale above)"
            + (", +: the cell's own place" if post.plane == pre.plane else ""),
            fontsize=9,
            pad=14,
        )
        for c, cell in enumerate(cells):
            axis = figure.add_subplot(sub[0, c])
            rows, columns = pre.plane
            axis.imshow(
                w[cell].reshape(rows, columns),
                cmap=WEIGHT_MAP,
                vmin=-limit,
                vmax=limit,
                interpolation="nearest",
            )
            y, x = divmod(cell, post.plane[1])
            if post.plane == pre.plane:  # the post cell's own place on the pre plane
                axis.plot([x], [y], marker="+", color="black", markersize=9, mew=1.5)
            axis.set_title(f"cell (x {x}, y {y})", fontsize=8)
            axis.set_xlabel("x", fontsize=7)
            axis.set_ylabel(f"y ({pre.short})", fontsize=7)
            axis.tick_params(labelsize=6)
    # "tight": the colour bar sits outside its axes, and its label must not be cut off.
    figure.savefig(path, format=chosen, dpi=DPI, bbox_inches="tight", pad_inches=0.2)


# ---------------------------------------------------------------------------------------------
# the output for a sample input


@dataclass(frozen=True)
class SampleField:
    """A generic boxes-like input of a width × height field: a small box and a big box."""

    values: np.ndarray  # (height, width)
    small: tuple[int, int]  # (x, y) centres
    big: tuple[int, int]
    small_radius: int
    big_radius: int


def sample_field(width: int, height: int) -> SampleField:
    """A small box in the upper left quarter and a big one in the lower right: for an 11×11 field
    the boxes task's 1-cell and 3×3 boxes; on larger fields both grow as in its scaled tests
    (radius 0/1/2 and 1/4/7 at 11/33/55) and filled cells carry (11/N)²."""
    multiplier = max(1, min(width, height) // 11)
    small_r, big_r = (multiplier - 1) // 2, (3 * multiplier - 1) // 2
    big_r = max(0, min(big_r, (min(width, height) - 1) // 2))
    fill = min(1.0, (11.0 / max(width, height)) ** 2)

    def centre(fraction: float, size: int, r: int) -> int:
        return min(max(round(fraction * (size - 1)), r), size - 1 - r)

    small = (centre(0.25, width, small_r), centre(0.25, height, small_r))
    big = (centre(0.7, width, big_r), centre(0.7, height, big_r))
    values = np.zeros((height, width))
    for (x, y), r in ((small, small_r), (big, big_r)):
        values[max(0, y - r) : y + r + 1, max(0, x - r) : x + r + 1] = fill
    return SampleField(values, small, big, small_r, big_r)


def _first_plane(ports: tuple[PortGene, ...]) -> tuple[int, PortGene] | None:
    """The offset (in the sheet's values) and the port of the first 2-D port in number order."""
    offset = 0
    for port in sorted(ports, key=lambda p: p.number):
        if len(port.geometry) == 2:
            return offset, port
        offset += port.vector_length
    return None


def sample_output(genotype: Genotype, net=None):
    """One step of the substrate for `sample_field` on its first 2-D input port (every other
    input 0): (that port, the sample, the whole output vector, and for a 2-D output port (that
    port, its values as (rows, columns), the answer (x, y): its first maximum, row-major) or
    None), or None when no input port is 2-D."""
    from ..runtime.kernels import new_state, step

    substrate = _substrate(genotype)
    found = _first_plane(substrate.inputs)
    if found is None:
        return None
    offset, port = found
    if net is None:
        net, _ = decode(genotype)
    sample = sample_field(*port.geometry)
    x = np.zeros(net.n_inputs)
    x[offset : offset + port.vector_length] = sample.values.ravel()  # row-major: x fastest
    out = np.zeros(net.n_outputs)
    state = new_state(net)
    step(net, state.buf, state.w, x, out)
    plane = None
    found = _first_plane(substrate.outputs)
    if found is not None:
        out_offset, out_port = found
        columns, rows = out_port.geometry
        values = out[out_offset : out_offset + out_port.vector_length].reshape(rows, columns)
        y, x_answer = divmod(int(np.argmax(values)), columns)
        plane = (out_port, values, (x_answer, y))
    return port, sample, out, plane


def draw_activation(
    genotype: Genotype, path: str | Path, *, format: str | None = None, net=None
) -> bool:
    """Draw `sample_output`: the sample input and the output it gives, the answer marked; False
    (nothing drawn) when no input port is 2-D."""
    from .plots import DPI, new_figure

    path = Path(path)
    chosen = _format(path, format)
    result = sample_output(genotype, net)
    if result is None:
        return False
    port, sample, out, plane = result
    width, height = port.geometry

    figure = new_figure(11.0, 5.0)
    figure.suptitle(f"{genotype.label}: the substrate's output for a sample input", fontsize=11)
    left = figure.add_axes((0.05, 0.12, 0.36, 0.72))
    image = left.imshow(sample.values, cmap="Greys", vmin=0, interpolation="nearest")
    left.set_title(
        f"input {port.name} ({width}×{height}): small box at {sample.small},\n"
        f"big box ({2 * sample.big_radius + 1}×{2 * sample.big_radius + 1}) centred at "
        f"{sample.big}",
        fontsize=9,
    )
    figure.colorbar(image, ax=left, shrink=0.8, label="input value")
    _axes_labels(left)
    right = figure.add_axes((0.55, 0.12, 0.36, 0.72))
    if plane is not None:
        out_port, values, (x_answer, y) = plane
        columns, rows = out_port.geometry
        image = right.imshow(values, cmap=ACTIVATION_MAP, interpolation="nearest")
        right.plot([x_answer], [y], marker="x", color="red", markersize=11, mew=2.5)
        text = f"the answer (highest output) at ({x_answer}, {y}), red ×"
        if (columns, rows) == (width, height):
            right.plot(
                [sample.big[0]], [sample.big[1]], marker="o", mfc="none", mec="white", ms=13, mew=2
            )
            d = math.dist((x_answer, y), sample.big)
            text += f";\nbig box centre {sample.big}, white ○: distance {d:.2f} cells"
        right.set_title(f"output {out_port.name} ({columns}×{rows}): {text}", fontsize=9)
        figure.colorbar(image, ax=right, shrink=0.8, label="output activation")
        _axes_labels(right)
    else:
        right.bar(range(len(out)), out, color="#5d6d7e")
        right.set_title("output sheet, value by value", fontsize=9)
        right.set_xlabel("output")
        right.set_ylabel("activation")
        right.set_ylim(-1.05, 1.05)
    figure.savefig(path, format=chosen, dpi=DPI)
    return True


def _integer_ticks(axis) -> None:
    from matplotlib.ticker import MaxNLocator

    axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    axis.yaxis.set_major_locator(MaxNLocator(integer=True))


def _axes_labels(axis) -> None:
    axis.set_xlabel("x (column)")
    axis.set_ylabel("y (row)")
    axis.tick_params(labelsize=7)
    _integer_ticks(axis)


# ---------------------------------------------------------------------------------------------
# a plastic substrate's weights over time

SNAPSHOTS = 8  # steps drawn in the strip (the first, the last and evenly between)
GENERIC_STEPS = 40  # steps of the generic input sequence


def _link_order(substrate: SubstrateGene) -> str:
    if substrate.link_form == "neuronself_recurrent":
        return "its own last output first"
    if substrate.link_form == "jordan_recurrent":
        return "the first layer's last ones the output sheet's last values"
    return "the layer below"


def episode_inputs(genotype: Genotype, scape: str, stored_config) -> np.ndarray | None:
    """A plastic substrate's inputs over one episode (seed 0) of its run's scape (`scape`, the
    run's stored configuration), for `draw_plasticity`; None for a fixed-weight core or a scape
    that cannot say (`Scape.episode_inputs`)."""
    if genotype.substrate is None or genotype.substrate.plasticity == "none":
        return None
    from ..config import from_stored
    from ..runtime.phenotype import compile_genotype
    from ..sims.registry import make_scape

    config = from_stored(scape, stored_config)
    net = compile_genotype(genotype, config.weight_clamp).agent_net
    return make_scape(scape, config.scape).episode_inputs(net, 0)


def generic_inputs(n_inputs: int, steps: int = GENERIC_STEPS) -> np.ndarray:
    """A fixed input sequence for a plastic substrate when no episode's inputs are given:
    values uniform in [-1, 1] from a generator seeded 0 (the same picture every time)."""
    return np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n_inputs))


def weights_over_time(net, inputs: np.ndarray) -> np.ndarray:
    """The Net's weights (its working copy w, edge order) before the first step and after each
    step over `inputs` from reset: (steps + 1, edges)."""
    from ..runtime.kernels import new_state, step

    state = new_state(net)
    out = np.zeros(net.n_outputs)
    history = [state.w.copy()]
    for x in np.asarray(inputs, dtype=np.float64):
        step(net, state.buf, state.w, x, out)
        history.append(state.w.copy())
    return np.array(history)


def draw_plasticity(
    genotype: Genotype,
    path: str | Path,
    inputs: np.ndarray | None = None,
    *,
    format: str | None = None,
    net=None,
) -> None:
    """A strip of heat maps: per link layer (rows), its (post, links-in) weight matrix at a few
    steps (columns) of a run from reset over `inputs` (an episode's inputs, or
    `generic_inputs`), beside the change of every weight over all the steps."""
    from ..runtime.substrate import link_layers
    from .plots import DPI, new_figure

    path = Path(path)
    chosen = _format(path, format)
    substrate = _substrate(genotype)
    if net is None:
        net, _ = decode(genotype)
    generic = inputs is None
    inputs = generic_inputs(net.n_inputs) if generic else np.asarray(inputs, dtype=np.float64)
    history = weights_over_time(net, inputs)
    steps = len(history) - 1
    shown = sorted({round(k * steps / (SNAPSHOTS - 1)) for k in range(SNAPSHOTS)})
    wiring = link_layers(substrate)
    names = _layers(substrate)
    limit = max(float(np.abs(history).max()), 1e-9)
    figure = new_figure(2.0 * (len(shown) + 1) + 1.0, 0.9 + 2.3 * len(wiring))
    source = "a generic input sequence (uniform in [-1, 1], seed 0)" if generic else "an episode"
    figure.suptitle(
        f"{genotype.label}: an {substrate.plasticity} substrate's weights over {steps} steps "
        f"of {source} (columns: each neurode's links in order, {_link_order(substrate)})",
        fontsize=10,
    )
    grid = figure.add_gridspec(len(wiring), len(shown) + 1, wspace=0.35, hspace=0.6)
    first = 0
    image = None
    for row, links in enumerate(wiring):
        count = len(links.post) * links.fan_in
        block = history[:, first : first + count].reshape(-1, len(links.post), links.fan_in)
        first += count
        for column, k in enumerate(shown):
            axis = figure.add_subplot(grid[row, column])
            image = axis.imshow(
                block[k],
                cmap=WEIGHT_MAP,
                vmin=-limit,
                vmax=limit,
                interpolation="nearest",
                aspect="auto",
            )
            axis.set_title(f"step {k}" if k else "step 0 (decoded)", fontsize=7)
            _integer_ticks(axis)
            if len(links.post) <= 12:
                axis.set_yticks(range(len(links.post)))
            axis.tick_params(labelsize=5)
            if column == 0:
                axis.set_ylabel(f"into {names[row + 1].short}", fontsize=7)
        axis = figure.add_subplot(grid[row, len(shown)])
        axis.plot(np.arange(steps + 1), block.reshape(steps + 1, -1), lw=0.6)
        axis.set_title("every weight", fontsize=7)
        axis.set_xlabel("step", fontsize=6)
        axis.tick_params(labelsize=5)
    bar = figure.add_axes((0.92, 0.15, 0.012, 0.7))
    figure.colorbar(image, cax=bar, label="weight")
    figure.savefig(path, format=chosen, dpi=DPI, bbox_inches="tight", pad_inches=0.2)
