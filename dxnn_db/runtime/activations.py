"""Activation functions (spec §1, docs/network.md): one definition plus one registration each.

The neuron's output is clamped to [-1, 1] by the network step, after the function.
"""

import math

from .. import catalog
from .registry import Registry

ACTIVATIONS = Registry("activation function", catalog.ACTIVATIONS)


@ACTIVATIONS.register("tanh")
def tanh(x):
    return math.tanh(x)


@ACTIVATIONS.register("sigmoid")
def sigmoid(x):
    return 1.0 / (1.0 + math.exp(-min(max(x, -500.0), 500.0)))


@ACTIVATIONS.register("sin")
def sin(x):
    return math.sin(x)


@ACTIVATIONS.register("cos")
def cos(x):
    return math.cos(x)


@ACTIVATIONS.register("gaussian")
def gaussian(x):
    x = min(max(x, -10.0), 10.0)
    return math.exp(-x * x)


@ACTIVATIONS.register("linear")
def linear(x):
    return x


@ACTIVATIONS.register("absolute")
def absolute(x):
    return abs(x)


@ACTIVATIONS.register("sqrt")
def sqrt(x):
    return math.sqrt(x) if x >= 0.0 else -math.sqrt(-x)  # sgn(x)·√|x|


@ACTIVATIONS.register("log")
def log(x):
    if x == 0.0:
        return 0.0
    return math.log(abs(x)) if x > 0.0 else -math.log(abs(x))  # sgn(x)·ln|x|


@ACTIVATIONS.register("sgn")
def sgn(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@ACTIVATIONS.register("bin")
def bin(x):  # noqa: A001 - the paper's name
    return 1.0 if x > 0.0 else 0.0


@ACTIVATIONS.register("trinary")
def trinary(x):
    return 1.0 if x >= 0.33 else (-1.0 if x <= -0.33 else 0.0)


@ACTIVATIONS.register("multiquadric")
def multiquadric(x):
    return math.sqrt(x * x + 0.01)


@ACTIVATIONS.register("quadratic")
def quadratic(x):
    return x * x if x >= 0.0 else -x * x


@ACTIVATIONS.register("mexican_hat")
def mexican_hat(x):
    return (1.0 - x * x) * math.exp(-x * x / 2.0)
