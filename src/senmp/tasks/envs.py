"""The Gymnasium environments of the tasks, registered without importing the tasks.

``import senmp`` registers them, so ``gymnasium.make("senmp/DoublePole-v0")`` and
``gymnasium.make("senmp/Navigation-v0")`` work after it. Without any senmp import, name the
package in the id, ``gymnasium.make("senmp:senmp/DoublePole-v0")``: Gymnasium imports the
module before the colon. (Gymnasium 1.x loads no plugin entry points, so a plain
``gymnasium.make`` can find third-party environments only after such an import.)
"""

from __future__ import annotations

from typing import Any

DOUBLE_POLE = "senmp/DoublePole-v0"
NAVIGATION = "senmp/Navigation-v0"

ENVS: dict[str, dict[str, Any]] = {
    DOUBLE_POLE: {"entry_point": "senmp.tasks.double_pole.env:DoublePoleEnv",
                  "max_episode_steps": 100_000},  # the thesis protocol's balanced episode
    NAVIGATION: {"entry_point": "senmp.tasks.navigation.env:NavigationEnv",
                 "max_episode_steps": 200},  # the thesis's turn of 200 steps (``time``)
}


def register_envs() -> None:
    """Register every senmp environment not registered yet (kwargs go to the env class)."""
    import gymnasium

    for env_id, spec in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, **spec)
