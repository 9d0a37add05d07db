"""Learning methods (spec §1, docs/network.md): one definition plus one registration each.

A rule maps (weight w, input x, output o, modulation m, parameters p, offset k of the neuron's
parameters in p) to the new weight; the network step applies it after each cycle and clamps the
result to ±WeightClamp. How many learning parameters a method takes is in dxnn_db/catalog.py.
"""

from .. import catalog
from .registry import Registry

LEARNING = Registry("learning method", catalog.LEARNING)


@LEARNING.register("none")  # code 0: the kernels skip neurons that do not learn
def none(w, x, o, m, p, k):
    return w


@LEARNING.register("hebbian")
def hebbian(w, x, o, m, p, k):
    return w + p[k] * x * o


@LEARNING.register("oja")
def oja(w, x, o, m, p, k):
    return w + p[k] * o * (x - o * w)


@LEARNING.register("neuromodulation")
def neuromodulation(w, x, o, m, p, k):
    eta, a, b, c, d = p[k], p[k + 1], p[k + 2], p[k + 3], p[k + 4]
    return w + m * eta * (a * x * o + b * x + c * o + d)
