"""senmp: the Stochastic Evolutionary Neuron Migration Process.

Neurons live in a plane; connection weights follow from their distance and phase (eq. 6.1); an
ensemble of networks evolves by per-neuron fitness-proportional resampling, and the spreading
neuron cloud anneals the search.
"""

from senmp import interrupts as _interrupts

_interrupts.hold_if_command()  # a Ctrl-C while the senmp command starts: one line, rc 130

__version__ = "0.1.0"

from senmp.api import evaluate, load_config, weights  # noqa: E402

__all__ = ["__version__", "evaluate", "load_config", "weights"]
