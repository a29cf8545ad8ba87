"""Any Gymnasium environment as an SENMP system (``<gymnasiumsystem>``).

Its registration is the ``gymnasiumsystem`` entry of ``senmp.config.systems.BUILTIN_SYSTEMS``.
"""

from senmp.tasks.gymnasium.task import GymnasiumTask

__all__ = ["GymnasiumTask"]
