"""Double pole balancing (thesis §7.2): physics, the task and a Gymnasium env.

The system ``<doublepolesystem>`` is :data:`.spec.SYSTEM`, named by ``senmp.tasks.SYSTEMS``;
importing this package registers the Gymnasium environment ``senmp/DoublePole-v0``.
"""

from senmp.tasks.double_pole.env import ENV_ID, DoublePoleEnv, DoublePoleError, register_env
from senmp.tasks.double_pole.task import DoublePoleTask

register_env()

__all__ = ["ENV_ID", "DoublePoleEnv", "DoublePoleError", "DoublePoleTask"]
