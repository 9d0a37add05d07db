"""Plain-text tables for the terminal, shared by the CLI and benchmarks/: padded columns, no cell
ever cut (a long name widens its column)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # report.py reads the database: a plain table must not import SQLAlchemy
    from .report import BatchSummary


def format_table(
    header: Sequence[str], rows: Sequence[Sequence[object]], left: tuple[int, ...] = (0,)
) -> str:
    """Columns padded to their widest cell; the `left` columns left-aligned, the rest right."""
    cells = [[str(cell) for cell in row] for row in [header, *rows]]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    return "\n".join(
        "  ".join(
            cell.ljust(width) if i in left else cell.rjust(width)
            for i, (cell, width) in enumerate(zip(row, widths, strict=True))
        ).rstrip()
        for row in cells
    )


def print_table(
    header: Sequence[str], rows: Sequence[Sequence[object]], left: tuple[int, ...] = (0,)
) -> None:
    print(format_table(header, rows, left))


def count_cell(value) -> str:
    """An evaluation count (or a mean of them) as a table cell: 1,234, or - when absent."""
    return "-" if value is None else f"{value:,.0f}"


def summary_cells(s: BatchSummary) -> list[str]:
    """solved, mean, median, std, neurons (min-max), generalization (min): one batch's cells."""
    neurons = (
        "-"
        if s.mean_neurons is None
        else (f"{s.mean_neurons:.2f} ({s.min_neurons}-{s.max_neurons})")
    )
    generalization = (
        "-"
        if s.mean_generalization is None
        else (f"{s.mean_generalization:.0f} (min {s.min_generalization})")
    )
    return [
        f"{s.solved}/{s.runs}",
        count_cell(s.mean_evaluations),
        count_cell(s.median_evaluations),
        count_cell(s.std_evaluations),
        neurons,
        generalization,
    ]
