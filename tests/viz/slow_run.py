"""A run for the serve tests: XOR, a pause after every generation so a page can watch it grow.

    python slow_run.py OUT GENERATIONS PAUSE_SECONDS
"""

import sys
import time
from pathlib import Path

import senmp
from senmp.run import Hook, Run

ROOT = Path(__file__).resolve().parents[2]


class Pause(Hook):
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def after_generation(self, run, result) -> None:
        print(result.generation, flush=True)
        time.sleep(self.seconds)


out, epochs, pause = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
config = senmp.load_config(ROOT / "examples/thesis/xor.xml").with_system(stopifoptimal=False)
try:
    Run(config.with_epochs(epochs), seed=7, out=out, hooks=[Pause(pause)]).run()
except KeyboardInterrupt:
    sys.exit(130)
