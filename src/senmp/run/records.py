"""The run directory: what a run leaves behind, written so that a crash loses nothing.

Per evaluated generation the run appends a row to ``generations.csv``, the ensemble to
``ensembles.f64`` and its fitness to ``fitness.f64`` (raw float64, C order), then replaces
``checkpoint.npz`` atomically. The checkpoint says how many generations count: on resume, rows
and blocks written after it are cut off, so the files always agree with the checkpoint.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from senmp.config import Config, config_to_xml, load_config
from senmp.errors import RunError
from senmp.model.network import NetworkSpec

CONFIG = "config.xml"
GENERATIONS = "generations.csv"
ENSEMBLES = "ensembles.f64"
FITNESS = "fitness.f64"
RECORDS = "records.json"
CHECKPOINT = "checkpoint.npz"
SUMMARY = "summary.json"
BASE_COLUMNS = ("generation", "evaluations", "best_fitness", "mean_fitness", "min_fitness",
                "mean_diameter")
_UMASK = os.umask(0)
os.umask(_UMASK)
LOGS = {"node_outputs": "node_outputs.f64", "action_potentials": "action_potentials.f64"}


def log_file(name: str) -> str:
    """File of a per-generation log: the node logs by their thesis names, others by key."""
    return LOGS.get(name, f"{name}.f64")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half.

    (Atomic against a crash of the process; no fsync, which would cost more than a whole XOR
    generation.)
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


class RunDirectory:
    """Writer of one run directory."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @classmethod
    def create(cls, path: str | Path, config: Config) -> RunDirectory:
        """A new run directory for ``config`` (which must carry its seed)."""
        out = cls(path)
        if out.path.exists() and any(out.path.iterdir()):
            raise RunError(f"{out.path}: the directory exists and is not empty (resume it with "
                           f"'senmp resume {out.path}' or choose another --out)")
        out.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out.path / CONFIG, config_to_xml(config))
        return out

    def config(self) -> Config:
        return load_config(self.path / CONFIG)

    # -- per generation ----------------------------------------------------------------------
    def append(self, row: dict[str, float], population: np.ndarray, fitness: np.ndarray,
               logs: dict[str, np.ndarray] | None = None) -> None:
        """Append one evaluated generation (before the checkpoint that makes it count)."""
        csv_path = self.path / GENERATIONS
        new = not csv_path.exists()
        with open(csv_path, "a", newline="") as fh:
            writer = csv.writer(fh)
            if new:
                writer.writerow(list(row))
            writer.writerow([_fmt(v) for v in row.values()])
        self._append_raw(ENSEMBLES, population)
        self._append_raw(FITNESS, fitness)
        shapes = {ENSEMBLES: list(population.shape), FITNESS: list(fitness.shape)}
        for key, arr in (logs or {}).items():
            self._append_raw(log_file(key), arr)
            shapes[log_file(key)] = list(np.shape(arr))
        rec = self.path / RECORDS
        if not rec.exists():
            atomic_write_text(rec, json.dumps({"dtype": "float64", "order": "C",
                                               "block_shapes": shapes}, indent=2))

    def _append_raw(self, name: str, arr: np.ndarray) -> None:
        with open(self.path / name, "ab") as fh:
            fh.write(np.ascontiguousarray(arr, dtype=np.float64).tobytes())

    def truncate(self, generations: int) -> None:
        """Cut records back to the first ``generations`` generations (resume after a crash)."""
        rec = self.path / RECORDS
        if rec.exists():
            shapes = json.loads(rec.read_text())["block_shapes"]
            for name, shape in shapes.items():
                size = int(np.prod(shape)) * 8 * generations
                p = self.path / name
                if p.exists() and p.stat().st_size > size:
                    with open(p, "r+b") as fh:
                        fh.truncate(size)
        csv_path = self.path / GENERATIONS
        if csv_path.exists():
            lines = csv_path.read_text().splitlines(keepends=True)
            if len(lines) > generations + 1:
                atomic_write_text(csv_path, "".join(lines[: generations + 1]))
        if generations == 0:
            logged = json.loads(rec.read_text())["block_shapes"] if rec.exists() else {}
            for name in (GENERATIONS, RECORDS, ENSEMBLES, FITNESS, *LOGS.values(), *logged):
                (self.path / name).unlink(missing_ok=True)

    # -- checkpoint and summary --------------------------------------------------------------
    def write_checkpoint(self, search: dict[str, Any], run: dict[str, Any],
                         task: dict[str, Any]) -> None:
        """Replace the checkpoint: the search's state (its header and every array as
        ``search__<name>``), the run's state and the task's, in one ``.npz`` without pickle."""
        arrays: dict[str, Any] = {
            "search_header": np.array(search["header"]),
            "run_header": np.array(json.dumps(run)),
        }
        for key, value in search.items():
            if key != "header":
                arrays[f"search__{key}"] = _numeric(value, f"search state {key!r}")
        scalars = {}
        for key, value in task.items():
            if isinstance(value, np.ndarray):
                arrays[f"task__{key}"] = value
            else:
                scalars[key] = value
        arrays["task_header"] = np.array(json.dumps(scalars))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(self.path / CHECKPOINT, buf.getvalue())

    def read_checkpoint(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
        p = self.path / CHECKPOINT
        if not p.exists():
            raise RunError(f"{self.path}: no {CHECKPOINT} (not a run directory, or the run "
                           f"stopped before its first generation was evaluated)")
        try:
            with np.load(p, allow_pickle=False) as z:
                search: dict[str, Any] = {"header": str(z["search_header"])}
                for key in z.files:
                    if key.startswith("search__"):
                        search[key[8:]] = z[key]
                if "search_population" in z.files:  # the format before search__ arrays
                    search["population"] = z["search_population"]
                run = json.loads(str(z["run_header"]))
                task: dict[str, Any] = json.loads(str(z["task_header"]))
                for key in z.files:
                    if key.startswith("task__"):
                        task[key[6:]] = z[key]
        except Exception as exc:  # any damage: truncated, foreign or garbled file
            reason = type(exc).__name__ if "pickle" in str(exc) else str(exc)
            raise RunError(f"{p}: unreadable checkpoint, not one written by senmp ({reason}); "
                           f"the run cannot be resumed from it") from None
        return search, run, task

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self.path / SUMMARY, json.dumps(summary, indent=2) + "\n")


def _numeric(value: Any, what: str) -> np.ndarray:
    """``value`` as a numeric array (a checkpoint holds no objects, so it loads without pickle)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{what}: a checkpoint stores numeric arrays, not {arr.dtype}")
    return arr


def _fmt(v: float) -> str:
    if isinstance(v, (int, np.integer)) or (isinstance(v, float) and v.is_integer()
                                            and abs(v) < 1e15):
        return str(int(v))
    return repr(float(v))


@dataclass
class RunRecord:
    """A run directory read back: everything a figure or an analysis needs."""

    path: Path
    config: Config
    spec: NetworkSpec
    summary: dict[str, Any]
    generations: dict[str, np.ndarray]
    ensembles: np.ndarray
    fitness: np.ndarray

    def log(self, name: str) -> np.ndarray | None:
        """A per-generation log as ``(G, ...)``, if recorded: the node logs
        (``node_outputs``, ``action_potentials``) or an extra the task records."""
        return _read_blocks(self.path, log_file(name), len(self.fitness))


def _read_blocks(path: Path, name: str, generations: int) -> np.ndarray | None:
    rec = path / RECORDS
    if not rec.exists() or not (path / name).exists():
        return None
    shape = json.loads(rec.read_text())["block_shapes"].get(name)
    if shape is None:
        return None
    block = int(np.prod(shape))
    count = min(generations, (path / name).stat().st_size // (8 * block))
    return np.memmap(path / name, dtype=np.float64, mode="r", shape=(count, *shape))


def load_run(path: str | Path) -> RunRecord:
    """Read a run directory (finished or not) written by :class:`RunDirectory`."""
    p = Path(path)
    if not (p / CONFIG).exists():
        raise RunError(f"{p}: not a run directory (no {CONFIG})")
    config = load_config(p / CONFIG)
    spec = NetworkSpec.from_config(config.network)
    summary = json.loads((p / SUMMARY).read_text()) if (p / SUMMARY).exists() else {}
    columns: dict[str, list[float]] = {}
    if (p / GENERATIONS).exists():
        with open(p / GENERATIONS, newline="") as fh:
            for row in csv.DictReader(fh):
                for k, v in row.items():
                    columns.setdefault(k, []).append(float(v))
    generations = {k: np.array(v) for k, v in columns.items()}
    count = len(generations.get("generation", []))
    ens = _read_blocks(p, ENSEMBLES, count)
    fit = _read_blocks(p, FITNESS, count)
    n = config.senmp.configs
    empty = np.zeros((0, n, spec.n, 6))
    return RunRecord(path=p, config=config, spec=spec, summary=summary, generations=generations,
                     ensembles=ens if ens is not None else empty,
                     fitness=fit if fit is not None else np.zeros((0, n)))
