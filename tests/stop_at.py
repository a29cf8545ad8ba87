"""A run hook for the resume tests: Ctrl-C, as a user would press it, after a generation."""

from senmp.run import Hook


class StopAt(Hook):
    """Raise KeyboardInterrupt after generation ``g`` is recorded (as Ctrl-C would)."""

    def __init__(self, g: int) -> None:
        self.g = g

    def after_generation(self, run, result) -> None:
        if result.generation == self.g:
            raise KeyboardInterrupt
