"""Figures, animation and HTML report of SENMP runs (thesis Figs. 14–16, 21–23, 26–28, 32–36).

Needs the optional extra ``pip install 'senmp[viz]'`` (Matplotlib, Pillow, imageio); the core
never imports this package. Figure functions take plain arrays and return Matplotlib figures;
``senmp.viz.runs`` draws them from run directories.
"""
