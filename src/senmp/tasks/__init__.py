"""The systems a network ensemble is evaluated on (thesis ch. 7), and how to add one."""

from senmp.config.systems import (
    SYSTEMS,
    Sizes,
    SystemProblem,
    SystemSpec,
    TaskFigure,
    register_system,
)
from senmp.tasks.base import Evaluation, Task, make_task

__all__ = ["SYSTEMS", "Evaluation", "Sizes", "SystemProblem", "SystemSpec", "Task", "TaskFigure",
           "make_task", "register_system"]
