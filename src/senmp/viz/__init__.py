"""Figures, animation and HTML report of SENMP runs (thesis Figs. 14–16, 21–23, 26–28, 32–36).

Needs the optional extra ``pip install 'senmp[viz]'`` (Matplotlib, Pillow, imageio); the core
never imports this package. Figure functions take plain arrays and return Matplotlib figures;
``senmp.viz.runs`` draws them from run directories.
"""

from typing import Any

_NOTEBOOK = ("fitness", "diameter", "distribution", "animate", "Animation")


def __getattr__(name: str) -> Any:
    """``senmp.viz.fitness`` and the other notebook figures (:mod:`senmp.viz.notebook`),
    imported on first use so that importing ``senmp.viz.cli`` loads no Matplotlib."""
    if name in _NOTEBOOK:
        from senmp.viz import notebook

        return getattr(notebook, name)
    raise AttributeError(f"module 'senmp.viz' has no attribute {name!r}")
