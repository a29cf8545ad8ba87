"""senmp: the Stochastic Evolutionary Neuron Migration Process.

Neurons live in a plane; connection weights follow from their distance and phase (eq. 6.1); an
ensemble of networks evolves by per-neuron fitness-proportional resampling, and the spreading
neuron cloud anneals the search.
"""

from senmp import interrupts as _interrupts

_interrupts.hold_if_command()  # a Ctrl-C while the senmp command starts: one line, rc 130

__version__ = "0.1.0"

from senmp import _numba_cache  # noqa: E402 - before anything of senmp imports Numba

_numba_cache.configure()

from senmp.api import evaluate, load_config, weights  # noqa: E402
from senmp.tasks.envs import register_envs  # noqa: E402

register_envs()  # gymnasium.make("senmp/DoublePole-v0") after `import senmp`

__all__ = ["__version__", "check_search", "check_task", "evaluate", "load_config", "load_policy",
           "weights"]


def __getattr__(name: str) -> object:
    """``senmp.check_search``, ``senmp.check_task`` and ``senmp.load_policy``, imported when
    first used (they load the search methods, the tasks and the run layer)."""
    if name == "check_search":
        from senmp.search.check import check_search

        return check_search
    if name == "check_task":
        from senmp.tasks.check import check_task

        return check_task
    if name == "load_policy":
        from senmp.run.export import load_policy

        return load_policy
    raise AttributeError(f"module 'senmp' has no attribute {name!r}")
