"""Any Gymnasium environment as an SENMP system (``<gymnasiumsystem>``).

Importing this package registers the task for ``<gymnasiumsystem>``.
"""

from senmp.tasks.gymnasium.task import GymnasiumTask

__all__ = ["GymnasiumTask"]
