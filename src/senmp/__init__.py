"""senmp: the Stochastic Evolutionary Neuron Migration Process."""

from senmp.config import load_config

__all__ = ["load_config"]
__version__ = "0.1.0"
