"""Helper processes: forked from the preloaded fork server, they behave as spawned ones did."""

from __future__ import annotations

import os
import pickle
import signal
import sys

import pytest

from dxnn_db.errors import ConfigError
from dxnn_db.evolution.processes import adopt_environment, helper_context

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="no fork server on Windows")


def _report(results, environment) -> None:
    adopt_environment(environment)
    results.put(
        (
            os.environ.get("DXNN_TEST_HELPER_MARK"),
            signal.getsignal(signal.SIGINT) == signal.SIG_IGN,
            "dxnn_db.evolution.generational" in sys.modules,  # preloaded, not imported by _report
        )
    )


def test_a_helper_is_forked_warm_ignores_ctrl_c_and_takes_the_parents_environment(monkeypatch):
    context = helper_context()  # the server may have started earlier, with another environment
    assert context.get_start_method() == "forkserver"
    monkeypatch.setenv("DXNN_TEST_HELPER_MARK", "set after the server started")
    results = context.Queue()
    helper = context.Process(target=_report, args=(results, dict(os.environ)))
    helper.start()
    try:
        assert results.get(timeout=120) == ("set after the server started", True, True)
    finally:
        helper.join(timeout=30)
    assert helper.exitcode == 0


def test_a_configuration_error_comes_back_from_a_helper_as_it_was_raised():
    """A helper sends its error to the parent pickled: the problems, not their joined text."""
    sent = ConfigError(["population_size must be an integer", "max_generations is unknown"])
    back = pickle.loads(pickle.dumps(sent))
    assert type(back) is ConfigError and back.problems == sent.problems
    assert str(back) == str(sent)
