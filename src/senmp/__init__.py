"""senmp: the Stochastic Evolutionary Neuron Migration Process.

Neurons live in a plane; connection weights follow from their distance and phase (eq. 6.1); an
ensemble of networks evolves by per-neuron fitness-proportional resampling, and the spreading
neuron cloud anneals the search.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "evaluate", "load_config", "weights"]


def __getattr__(name: str) -> object:
    """``senmp.evaluate`` etc., imported on first use (``senmp --help`` needs no Numba)."""
    if name in __all__:
        from senmp import api

        return getattr(api, name)
    raise AttributeError(f"module 'senmp' has no attribute {name!r}")
