"""``--log tensorboard:DIR``: a run's scalars as TensorBoard event files (``tensorboardX``).

Each run is the folder ``DIR/NAME`` (:func:`~senmp.run.loggers.run_name`; ``NAME-2``, … when
another run has that name already), beside its event files a small ``senmp-run.json`` naming
the run directory it belongs to and the last generation written. A resumed run continues the
folder: its writer starts with ``purge_step`` at the next generation, so that TensorBoard hides
anything written after that mark before the run stopped, and no step appears twice.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from senmp._atomic import atomic_write_text
from senmp._optional import require
from senmp.errors import RunError
from senmp.registry import failure
from senmp.run.loggers import Logger, run_identity

if TYPE_CHECKING:
    from senmp.run.loop import Run

META = "senmp-run.json"
"""The file beside a run's event files that names its run directory and last step."""


class TensorBoardLogger(Logger):
    """The scalars of every generation (step = generation), the configuration and the
    summary as text, in ``DIR/NAME``."""

    kind = "tensorboard"

    def __init__(self, target: str) -> None:
        super().__init__(target)
        self._tbx = require("tensorboardX", f"--log tensorboard:{target}")
        self.root = Path(target)
        self.writer: Any = None

    def _fail(self, what: str, exc: BaseException) -> RunError:
        return RunError(f"--log tensorboard:{self.target}: {what} failed ({failure(exc)})")

    def open(self, run: Run, name: str) -> int:
        identity = run_identity(run)
        base, k, last = name, 1, 0
        try:
            while True:
                self.logdir = self.root / base
                self.meta = self.logdir / META
                if not self.meta.exists():
                    self.logdir.mkdir(parents=True, exist_ok=True)
                    break
                try:
                    held = json.loads(self.meta.read_text(encoding="utf-8"))
                except (ValueError, UnicodeDecodeError):
                    raise RunError(f"{self.meta}: not the senmp-run.json of a TensorBoard "
                                   f"folder of senmp (damaged?)") from None
                if isinstance(held, dict) and held.get("run") == identity:
                    step = held.get("last")
                    if not isinstance(step, int) or isinstance(step, bool) or step < 0:
                        raise RunError(f"{self.meta}: 'last' must be a whole number >= 0")
                    last = step
                    break
                k += 1
                base = f"{name}-{k}"
            self._write_meta(identity, last)
            self.identity = identity
            # a file of its own: the default name has whole seconds, and a run resumed within
            # the second it stopped in would truncate the file it wrote
            self.writer = self._tbx.SummaryWriter(
                str(self.logdir), purge_step=last + 1 if last else None,
                filename_suffix=f".{os.getpid()}.{time.time_ns()}")
        except OSError as exc:
            raise self._fail("opening the folder", exc) from None
        return last

    def _write_meta(self, identity: str, last: int) -> None:
        # not synced: after a crash the writer's purge_step hides what it may have missed
        atomic_write_text(self.meta, json.dumps({"run": identity, "last": last}) + "\n",
                          fsync=False)

    def scalars(self, step: int, values: dict[str, float]) -> None:
        try:
            for key, value in values.items():
                self.writer.add_scalar(key, value, step)
            self.writer.flush()  # on disk before the folder says the step is there
            self._write_meta(self.identity, step)
        except OSError as exc:
            raise self._fail(f"writing generation {step}", exc) from None

    def params(self, values: dict[str, str]) -> None:
        rows = "\n".join(f"| {k} | {v} |" for k, v in values.items())
        self.writer.add_text("configuration", f"| attribute | value |\n| --- | --- |\n{rows}", 0)

    def summary(self, summary: dict[str, Any]) -> None:
        self.writer.add_text("summary", "```\n" + json.dumps(summary, indent=1) + "\n```",
                             self.last)

    def close(self, status: str) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except OSError as exc:
                raise self._fail("closing the event file", exc) from None
            self.writer = None
