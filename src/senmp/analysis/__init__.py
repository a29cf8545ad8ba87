"""Statistics computed from ensembles and run directories (pure NumPy, no plotting).

- :mod:`senmp.analysis.plasticity` — the synaptic-plasticity study of §8.5 (eq. 8.1,
  Tables 9–11);
- :mod:`senmp.analysis.symmetry` — the mirror axis of a navigation ensemble (§8.2, Fig. 46);
- :mod:`senmp.analysis.thesis_tables` — the thesis's published values of Tables 5–11.
"""
