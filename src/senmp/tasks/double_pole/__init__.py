"""Double pole balancing (thesis §7.2): physics, the task and a Gymnasium env.

The task of ``<doublepolesystem>`` is registered in ``senmp.config.systems``; importing this
package registers the Gymnasium environment ``senmp/DoublePole-v0``.
"""

from senmp.tasks.double_pole.env import ENV_ID, DoublePoleEnv, DoublePoleError, register_env
from senmp.tasks.double_pole.task import DoublePoleTask

register_env()

__all__ = ["ENV_ID", "DoublePoleEnv", "DoublePoleError", "DoublePoleTask"]
