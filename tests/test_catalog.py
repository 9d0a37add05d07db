"""The name catalogue (dxnn_db/catalog.py) and the implementations registered against it agree."""

from __future__ import annotations

import pytest

from dxnn_db import catalog
from dxnn_db.evolution.tuning import strategies
from dxnn_db.runtime import reference
from dxnn_db.runtime.activations import ACTIVATIONS
from dxnn_db.runtime.learning import LEARNING
from dxnn_db.runtime.registry import Registry


def test_compiled_activations_are_exactly_the_catalogue_in_code_order():
    assert ACTIVATIONS.tags == catalog.ACTIVATIONS
    assert [ACTIVATIONS.code(tag) for tag in catalog.ACTIVATIONS] == list(
        range(len(catalog.ACTIVATIONS))
    )


def test_compiled_learning_methods_are_exactly_the_catalogue_with_none_first():
    assert LEARNING.tags == catalog.LEARNING
    assert LEARNING.code("none") == 0


def test_the_reference_evaluator_knows_every_catalogued_name():
    assert set(reference.ACTIVATIONS) == set(catalog.ACTIVATIONS)
    assert set(reference.LEARNING) == set(catalog.LEARNING)


def test_tuning_strategies_are_exactly_the_catalogue():
    assert set(strategies()) == set(catalog.TUNING_STRATEGIES)


def test_a_name_missing_from_the_catalogue_cannot_be_registered():
    registry = Registry("activation function", catalog.ACTIVATIONS)
    with pytest.raises(ValueError, match="not in dxnn_db/catalog.py"):
        registry.register("swish")(lambda x: x)


def test_missing_extra_names_the_install_command(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "cma" else real(name, *a)
    )
    assert catalog.missing_extra("cmaes") == (
        "tuning = 'cmaes' needs the cma package: pip install 'dxnn_db[cmaes]'"
    )
    assert catalog.missing_extra("rim") is None


def test_a_strategy_without_its_package_is_refused_when_configured(monkeypatch):
    import importlib.util

    from dxnn_db.config import resolve
    from dxnn_db.errors import ConfigError

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "cma" else real(name, *a)
    )
    with pytest.raises(ConfigError, match=r"--set tuning=cmaes: tuning = 'cmaes' needs the cma"):
        resolve("xor", sets=["tuning=cmaes"])
