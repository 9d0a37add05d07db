"""DXNN: a memetic topology and weight evolving neural network, its genotypes in SQL tables.

`dxnn_db.evolve(problem, …)` evolves a network and `dxnn_db.load(agent or file)` gives one back
(docs/api.md); `dxnn_db.export_onnx(agent, path)` writes one as ONNX (docs/onnx.md). The `dxnn`
command does the same from a shell. Importing the package is cheap: the API is imported on first
use.
"""

__version__ = "0.1.0"
__all__ = [
    "Champion",
    "Evaluation",
    "Network",
    "Option",
    "Port",
    "Result",
    "Scape",
    "delete",
    "evolve",
    "export_onnx",
    "load",
    "populations",
    "print_progress",
    "resume",
    "sql",
]

_LAZY = {
    "evolve": "api",
    "resume": "api",
    "load": "api",
    "sql": "api",
    "populations": "api",
    "delete": "api",
    "print_progress": "api",
    "export_onnx": "onnx_file",
    "Result": "api",
    "Champion": "api",
    "Network": "runtime.network",
    "Scape": "sims.base",
    "Port": "sims.ports",
    "Evaluation": "sims.base",
    "Option": "sims.ports",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
