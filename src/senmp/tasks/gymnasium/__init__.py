"""Any Gymnasium environment as an SENMP system (``<gymnasiumsystem>``).

Its system is :data:`.spec.SYSTEM`, the ``gymnasiumsystem`` entry of ``senmp.tasks.SYSTEMS``.
"""

from senmp.tasks.gymnasium.task import GymnasiumTask

__all__ = ["GymnasiumTask"]
