"""The run's state: its counts and outcomes so far, typed, and as a checkpoint holds them.

A checkpoint stores the state as the JSON object ``run_header``, one key per field (the format
of every version: checkpoints of versions before ``epochs`` was recorded resume with it unset).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from senmp.errors import RunError


@dataclass
class RunState:
    """What a run has done so far; a resumed run continues from the one in its checkpoint."""

    seed: int
    generation: int = 0                  # generations evaluated (and, with a directory, recorded)
    evaluations: int = 0                 # networks evaluated, up to the solution when it stopped
    best_fitness: float | None = None    # best of any generation so far
    solved: bool = False
    solved_generation: int | None = None
    solved_evaluations: int | None = None    # evaluations up to and including the solution
    milestones: dict[str, int | None] = field(default_factory=dict)  # name → first generation
    wall_seconds: float = 0.0            # over every process that ran it
    finished: bool = False               # solved with stopifoptimal, or at its epochs
    epochs: int | None = None            # the bound run() used (None before the first run())

    def to_header(self) -> dict[str, Any]:
        """The state as the checkpoint's ``run_header`` holds it (a JSON object)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_header(cls, header: dict[str, Any], where: Path, *, seed: int | None,
                    recorded: int) -> RunState:
        """The state of a checkpoint's ``run_header``, refused (one :class:`RunError` naming
        ``where``) if :class:`Run` cannot have written it: a field of the wrong type, a seed
        other than ``seed`` (``config.xml``'s, if it has one), more generations than
        ``recorded``."""
        def count(key: str, optional: bool = False) -> Any:
            v = header.get(key)
            if optional and v is None:
                return None
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise bad_checkpoint(where, f"'{key}' is {v!r}, not a count")
            return v

        def number(key: str) -> float | None:
            v = header.get(key)
            if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool)
                                  or not math.isfinite(v)):
                raise bad_checkpoint(where, f"'{key}' is {v!r}, not a finite number")
            return None if v is None else float(v)

        def flag(key: str) -> bool:
            v = header.get(key)
            if not isinstance(v, bool):
                raise bad_checkpoint(where, f"'{key}' is {v!r}, not true or false")
            return v

        state_seed = count("seed")
        generation, evaluations = count("generation"), count("evaluations")
        finished, solved = flag("finished"), flag("solved")
        milestones = header.get("milestones")
        if not isinstance(milestones, dict):
            raise bad_checkpoint(where, "'milestones' is missing")
        for name, first in milestones.items():
            if first is not None and (not isinstance(first, int) or isinstance(first, bool)):
                raise bad_checkpoint(where, f"milestone {name!r} is {first!r}, not a generation")
        best, wall = number("best_fitness"), number("wall_seconds")
        if seed is not None and state_seed != seed:
            raise bad_checkpoint(where, f"seed {state_seed} but config.xml says {seed}")
        if generation > recorded:
            raise bad_checkpoint(where, f"generation {generation} but the records hold only "
                                        f"{recorded}")
        return cls(seed=state_seed, generation=generation, evaluations=evaluations,
                   best_fitness=best, solved=solved,
                   solved_generation=count("solved_generation", optional=True),
                   solved_evaluations=count("solved_evaluations", optional=True),
                   milestones=dict(milestones), wall_seconds=wall or 0.0, finished=finished,
                   epochs=count("epochs", optional=True))


def bad_checkpoint(where: Path, what: str) -> RunError:
    """The one-line refusal of a checkpoint ``where`` that cannot be resumed from."""
    return RunError(f"{where}: {what}; the run cannot be resumed from it")
