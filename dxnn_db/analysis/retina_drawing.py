"""A retina substrate drawn where its neurodes sit: the pixels below (left half at x < 0), the
hidden plane in the middle, the two answers above, every link of nonzero weight a line (red
positive, blue negative, its width and opacity by |w|), each neurode coloured by its community
in the best split Newman's Q found (analysis/modularity.py). The bench draws its most and its
least modular champion with it (docs/retina.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..genotype import Genotype
from .modularity import net_modularity

# A 2-D plane's second grid axis (y) drawn as a small shift, so its rows do not overlap.
ROW_SHIFT = (0.18, 0.12)


def positions(genotype: Genotype) -> np.ndarray:
    """(x, y) on the page of every node of the decoded Net: inputs, then hidden, then outputs."""
    from ..runtime.substrate import layout

    rows = []
    for coordinates in layout(genotype.substrate):
        for layer, depth, y, x in coordinates:
            if layer == -1.0 and depth > 0:  # the bias port, at the sheet's centre below it
                rows.append((0.0, -1.35))
            else:
                rows.append((x + ROW_SHIFT[0] * y, layer + ROW_SHIFT[1] * y))
    return np.array(rows)


def answers_reached(genotype: Genotype) -> bool:
    """Whether some link of nonzero weight reaches each answer neurode: a champion whose answer
    has none answers a constant, however modular its other links look."""
    from ..runtime.phenotype import compile_genotype

    net = compile_genotype(genotype).agent_net
    weights = np.asarray(net.params[: net.n_edges])
    for source in net.out_src:
        j = int(source) - net.n_inputs  # the neuron feeding this answer
        if source < 0 or j < 0 or not weights[net.edge_ptr[j] : net.edge_ptr[j + 1]].any():
            return False
    return True


def draw_retina_substrate(genotype: Genotype, path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..runtime.phenotype import compile_genotype

    net = compile_genotype(genotype).agent_net
    found = net_modularity(net)
    where = positions(genotype)
    community = dict(zip(found["node_ids"], found["labels"], strict=True))
    weights = np.asarray(net.params[: net.n_edges])
    largest = float(np.abs(weights).max()) or 1.0
    fig, ax = plt.subplots(figsize=(7, 6))
    for j in range(net.n_neurons):
        post = net.n_inputs + j
        for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
            w = weights[e]
            if w == 0.0:
                continue
            pre = int(net.edge_src[e])
            strength = abs(w) / largest
            ax.plot(
                *zip(where[pre], where[post], strict=True),
                color="tab:red" if w > 0 else "tab:blue",
                linewidth=0.4 + 2.5 * strength,
                alpha=0.15 + 0.6 * strength,
                zorder=1,
            )
    palette = plt.get_cmap("tab10")
    for node, (x, y) in enumerate(where):
        label = community.get(node)
        ax.scatter(
            x,
            y,
            s=140,
            zorder=2,
            color="white" if label is None else palette(label % 10),
            edgecolors="black",
        )
    for k, name in enumerate(("left", "right")):
        x, y = where[net.n_inputs + net.n_neurons - 2 + k]
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(0, 10), ha="center")
    ax.annotate(
        "bias", where[net.n_inputs - 1], textcoords="offset points", xytext=(0, -18), ha="center"
    )
    ax.axvline(0.0, color="grey", linewidth=0.5, linestyle=":")
    ax.set_title(
        f"{title}\n{found['communities']} communities (colours), {found['edges']} links", fontsize=9
    )
    ax.set_xlabel("x (left half < 0)")
    ax.set_yticks([-1, 0, 1], ["pixels", "hidden", "answers"])
    ax.set_xlim(-1.5, 1.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
