"""What a helper process needs, loaded once into the fork server its helpers are forked from.

`processes.helper_context` starts a multiprocessing fork server with this module preloaded: the
server imports the driver and the store's modules (SQLAlchemy, the ORM), and runs one episode
and one solution report of a seeded network of each scape the parent names (the variable
WARM_VARIABLE: a JSON list of [scape, stored configuration]), so numba's compiled kernels are
loaded from its cache there. Every helper is then a fork of that process and starts with all of
it in memory, instead of paying the imports and the cache loads again as a spawned one does
(what is left is the database driver's dialect, imported when the helper opens its store).

The server must stay safe to fork: nothing here opens a database, an engine or a thread, and
nothing here may fail the server (a warm-up that raises is skipped: helpers load it themselves).
"""

from __future__ import annotations

import contextlib
import json
import os

import numpy as np

from ..config import from_stored
from ..runtime.phenotype import compile_genotype
from ..sims.registry import make_scape, scape_spec
from ..store import open_store  # noqa: F401  (the helpers open their own store)
from . import experiments, generational, runs  # noqa: F401
from .initialize import seed_genotype
from .processes import WARM_VARIABLE


def warm_up(scape: str, config) -> None:
    """Load a scape's compiled kernels: one episode and one solution report of a seed network."""
    genome = seed_genotype(scape_spec(scape), config, np.random.default_rng(0), "warm-up/0")
    net = compile_genotype(genome).agent_net
    world = make_scape(scape, config.scape)
    world.evaluate(net, 0)
    world.solution_report(net)
    if config.tuning == "cmaes":
        from ..optional import import_without_plotting

        import_without_plotting("cma")


def _warm_named() -> None:
    for scape, stored in json.loads(os.environ.get(WARM_VARIABLE) or "[]"):
        # Never fail the server: the helpers would load it themselves.
        with contextlib.suppress(Exception):
            warm_up(scape, from_stored(scape, stored))


_warm_named()
