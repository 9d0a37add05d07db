"""Fitness functions for the API tests: importable by name, as workers and resume need them."""

from __future__ import annotations

PATTERNS = [((-1.0, -1.0), -1.0), ((-1.0, 1.0), 1.0), ((1.0, -1.0), 1.0), ((1.0, 1.0), -1.0)]


def xor_fitness(net):
    """The xor scape's rules, in Python."""
    errors = []
    for inputs, target in PATTERNS:
        net.reset()
        errors.append(net.step(inputs)[0] - target)
    return 1.0 / (sum(e * e for e in errors) + 1e-5), all(abs(e) <= 0.5 for e in errors)


def returns_text(net):
    return "high"
