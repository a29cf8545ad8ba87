"""The command layer's own modules: what combines ``senmp.analysis`` with ``senmp.viz``.

The analysis and the figures are independent of each other (neither imports the other); the
built-in analyses (:mod:`senmp.commands.analyses`), their figures
(:mod:`senmp.commands.chapter8`) and ``senmp analysis`` (:mod:`senmp.commands.analysis`) need
both, so they sit above both, beside ``senmp.cli``.
"""
