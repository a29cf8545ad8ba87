"""The systems a network ensemble is evaluated on (thesis ch. 7)."""

from senmp.tasks.base import Evaluation, Task, make_task, register

__all__ = ["Evaluation", "Task", "make_task", "register"]
