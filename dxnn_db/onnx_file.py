"""`dxnn_db.export_onnx(agent, path)` and `dxnn export --format onnx`: an agent to an ONNX file.

The agent is a stored reference (POPULATION/SERIAL, or POPULATION for its champion) or a genotype
file (FILE.json); either way it becomes the portable document first (evolution/transfer.py), so
the model's metadata says the same as `dxnn export`'s JSON would. The graph itself is
runtime/onnx_export.py.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

from .errors import UserError

EXTRA_HINT = "pip install 'dxnn_db[onnx]'"


def require_onnx(what: str) -> None:
    """A UserError naming the extra when the onnx package is missing (nothing is imported)."""
    if importlib.util.find_spec("onnx") is None:
        raise UserError(f"{what} needs the onnx package: {EXTRA_HINT}")


def export_onnx(agent: str | Path, path: str | Path, *, db: str | None = None) -> Path:
    """Write `agent` (a stored "POPULATION/SERIAL" in database `db`, or a FILE.json) as one
    sense-think step in ONNX (docs/onnx.md); returns the path written."""
    from .portable import check_writable

    require_onnx("ONNX export")
    path = Path(path)
    check_writable(path)  # before any work
    document, label = _document(agent, db)
    write_model(model_of(document, label), path)
    return path


def _document(agent: str | Path, db: str | None) -> tuple[dict[str, Any], str]:
    """The portable document of `agent` and the label errors name it by."""
    file = Path(agent)
    if isinstance(agent, Path) or file.suffix == ".json":
        from .portable import read_file

        return read_file(file), file.stem
    from .analysis.queries import find_agent
    from .evolution.transfer import export_agent
    from .store import READ, open_store

    store = open_store(db, READ)
    try:
        with store.read() as session:
            population, row = find_agent(session, str(agent))
            return export_agent(session, population, row), f"{population.name}/{row.serial}"
    finally:
        store.dispose()


def model_of(document: dict[str, Any], label: str, origin: str | None = None):
    """The ONNX model (onnx.ModelProto) of a portable document."""
    from .portable import genotype_from_dict, scape_of, weight_clamp_of
    from .runtime.onnx_export import build_model
    from .runtime.phenotype import DEFAULT_WEIGHT_CLAMP

    origin = origin or label
    genotype = genotype_from_dict(document, label, origin)
    clamp = weight_clamp_of(document, origin) or DEFAULT_WEIGHT_CLAMP
    source = document.get("source") if isinstance(document.get("source"), dict) else {}
    population = source.get("population")
    serial = source.get("serial")
    metadata = {
        "agent": f"{population}/{serial}" if population is not None else label,
        "population": population,
        "fitness": source.get("fitness"),
        "scape": scape_of(document, origin),
        "dxnn_db": _version(),
    }
    return build_model(genotype, weight_clamp=clamp, metadata=metadata)


def _version() -> str:
    from . import __version__

    return __version__


def write_model(model, path: Path) -> None:
    """Write the model whole or not at all, as every output file (portable.write_output)."""
    from .portable import write_output

    write_output(path, model.SerializeToString())
