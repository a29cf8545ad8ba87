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
from dataclasses import dataclass, field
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
    """A run directory read back: everything a figure or an analysis needs.

    ``notes`` says what :func:`load_run` left out (the generation a stopped run was writing);
    ``block_shapes`` is the block shape of each raw file, checked against the configuration.
    """

    path: Path
    config: Config
    spec: NetworkSpec
    summary: dict[str, Any]
    generations: dict[str, np.ndarray]
    ensembles: np.ndarray
    fitness: np.ndarray
    notes: list[str] = field(default_factory=list)
    block_shapes: dict[str, tuple[int, ...]] = field(default_factory=dict)
    _finite: np.ndarray | None = field(default=None, repr=False, compare=False)

    def finite_networks(self) -> np.ndarray:
        """``(G, N)``, True where a network's genes and fitness are all finite.

        A run keeps the genes of a network that went non-finite (it counts as a failure);
        readers leave such networks out, and the first call says so in ``notes``.
        """
        if self._finite is None:
            ok = np.isfinite(np.asarray(self.fitness))
            for start in range(0, len(ok), 256):
                block = np.asarray(self.ensembles[start:start + 256])
                ok[start:start + 256] &= np.isfinite(block).all(axis=(2, 3))
            bad = np.flatnonzero((~ok).any(axis=1))
            if len(bad):
                self.notes.append(
                    f"{int((~ok).sum())} networks in {len(bad)} generations (the first in "
                    f"generation {bad[0] + 1}) have non-finite genes ({ENSEMBLES}) or fitness "
                    f"({FITNESS}): they are left out of the figures")
            self._finite = ok
        return self._finite

    def log(self, name: str) -> np.ndarray | None:
        """A per-generation log as ``(G, ...)``, if recorded: the node logs
        (``node_outputs``, ``action_potentials``) or an extra the task records."""
        shape = self.block_shapes.get(log_file(name))
        if shape is None:
            return None
        return _read_blocks(self.path, log_file(name), len(self.fitness), shape)


def _read_blocks(path: Path, name: str, generations: int,
                 shape: tuple[int, ...]) -> np.ndarray | None:
    """The first ``generations`` blocks of raw file ``name`` (checked by :func:`load_run`)."""
    if not (path / name).exists() or generations == 0:
        return None
    try:
        return np.memmap(path / name, dtype=np.float64, mode="r",
                         shape=(generations, *shape))
    except (OSError, ValueError) as exc:
        raise RunError(f"{path / name}: cannot read ({_reason(exc)})") from None


def load_run(path: str | Path) -> RunRecord:
    """Read a run directory (finished or not) written by :class:`RunDirectory`.

    A run stopped while writing a generation leaves that generation in some files and not in
    others: it is left out (and said in ``notes``). Any other damage, or a file that does not
    fit the configuration, raises :class:`RunError` naming the file (and line) in one line.
    """
    p = Path(path)
    _check_run_directory(p)
    config = load_config(p / CONFIG)
    spec = NetworkSpec.from_config(config.network)
    notes: list[str] = []
    cut: list[str] = []
    generations = _read_generations(p / GENERATIONS, cut)
    shapes = _read_block_shapes(p, config.senmp.configs, spec.n)
    count = _count_generations(p, len(generations.get("generation", [])), shapes, cut, notes)
    generations = {k: v[:count] for k, v in generations.items()}
    ens = _read_blocks(p, ENSEMBLES, count, shapes[ENSEMBLES])
    fit = _read_blocks(p, FITNESS, count, shapes[FITNESS])
    return RunRecord(path=p, config=config, spec=spec, summary=_read_summary(p / SUMMARY),
                     generations=generations,
                     ensembles=ens if ens is not None else np.zeros((0, *shapes[ENSEMBLES])),
                     fitness=fit if fit is not None else np.zeros((0, *shapes[FITNESS])),
                     notes=notes, block_shapes=shapes)


# -- checks of load_run: one place for every reader (plot, report, animate, analysis) ----------
def _reason(exc: BaseException) -> str:
    return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)


def _check_run_directory(p: Path) -> None:
    if not p.exists():
        raise RunError(f"{p}: no such run directory (the path does not exist)")
    if not p.is_dir():
        raise RunError(f"{p}: not a run directory (it is a file)")
    if not (p / CONFIG).exists():
        raise RunError(f"{p}: not a run directory (no {CONFIG})")


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: cannot read ({_reason(exc)})") from None


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(_read_text(path))
    except json.JSONDecodeError as exc:
        raise RunError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column "
                       f"{exc.colno}); {what}") from None


def _read_summary(path: Path) -> dict[str, Any]:
    """The summary of a finished run; none (``{}``) while a run is running or interrupted.

    It is written in one atomic step, so an empty or garbled file is damage, not a stopped run.
    """
    if not path.exists():
        return {}
    remedy = "remove it to read the run as unfinished"
    summary = _read_json(path, remedy)
    if not isinstance(summary, dict):
        raise RunError(f"{path}: not a summary (a JSON object expected); {remedy}")
    for key in ("generations", "evaluations", "solved_generation", "solved_evaluations"):
        value = summary.get(key)
        if value is not None and (type(value) is not int or value < 0):
            raise RunError(f"{path}: '{key}' must be a whole number >= 0 or null, got "
                           f"{json.dumps(value)[:40]}; {remedy}")
    return summary


def _read_block_shapes(p: Path, configs: int, neurons: int) -> dict[str, tuple[int, ...]]:
    """Block shape per raw file from ``records.json``, checked against the configuration.

    Without ``records.json`` (a run stopped during its first generation) the shapes of the
    ensembles and fitness follow from the configuration.
    """
    expected = {ENSEMBLES: (configs, neurons, 6), FITNESS: (configs,)}
    path = p / RECORDS
    if not path.exists():
        return expected
    rec = _read_json(path, "the run's raw records cannot be read")
    if not isinstance(rec, dict) or not isinstance(rec.get("block_shapes"), dict):
        raise RunError(f"{path}: no 'block_shapes' object (not written by senmp)")
    if rec.get("dtype", "float64") != "float64" or rec.get("order", "C") != "C":
        got = f"{json.dumps(rec.get('dtype'))[:20]} in order {json.dumps(rec.get('order'))[:20]}"
        raise RunError(f"{path}: records must be float64 in C order, got {got}")
    shapes: dict[str, tuple[int, ...]] = {}
    for name, shape in rec["block_shapes"].items():
        if (not isinstance(shape, list) or not shape
                or not all(type(d) is int and 0 < d <= 2**31 for d in shape)):
            raise RunError(f"{path}: block shape of '{name}' must be a list of positive "
                           f"integers, got {json.dumps(shape)[:40]}")
        if "/" in name or "\\" in name or name.startswith("."):
            raise RunError(f"{path}: '{name[:40]}' is not a file of the run directory")
        shapes[name] = tuple(shape)
    for name, shape in expected.items():
        if shapes.get(name) != shape:
            got = "missing" if name not in shapes else "×".join(map(str, shapes[name]))
            raise RunError(f"{path}: blocks of {name} are {got}, but {CONFIG} gives "
                           f"{'×'.join(map(str, shape))} ({configs} networks of {neurons} "
                           f"neurons)")
    return shapes


def _read_generations(path: Path, cut: list[str]) -> dict[str, np.ndarray]:
    """The complete rows of ``generations.csv`` as columns.

    The last row may be cut (the run stopped while writing it, or the disk filled): it is left
    out and said in ``cut``. A bad row before the last is damage and raises, naming the line.
    """
    if not path.exists():
        return {}
    lines = _read_text(path).split("\n")  # the last item is what follows the last line end
    if len(lines) < 2 or not lines[0].strip():
        return {}  # empty, or stopped while writing the header
    header = lines[0].rstrip("\r").split(",")
    if header[0] != "generation" or len(set(header)) != len(header) or not all(header):
        raise RunError(f"{path}:1: not the header of a run's generations (comma-separated "
                       f"unique column names, the first 'generation')")
    rows: list[list[float]] = []
    last = len(lines) - 1 if lines[-1] else len(lines) - 2  # index of the last line with text
    for i in range(1, last + 1):
        problem = _row_problem(lines[i], len(header), len(rows) + 1, complete=i < len(lines) - 1)
        if problem is None:
            rows.append([float(v) for v in lines[i].rstrip("\r").split(",")])
        elif i == last:
            cut.append(f"{path.name}:{i + 1}: {problem}")
        else:
            raise RunError(f"{path}:{i + 1}: {problem}")
    table = np.array(rows, dtype=np.float64).reshape(len(rows), len(header))
    return {name: table[:, j].copy() for j, name in enumerate(header)}


def _row_problem(line: str, width: int, generation: int, *, complete: bool) -> str | None:
    """What is wrong with one row of ``generations.csv`` (None if nothing)."""
    if not complete:
        return "no line end"
    fields = line.rstrip("\r").split(",")
    if len(fields) != width:
        return f"{len(fields)} values where the header names {width}"
    for j, text in enumerate(fields):
        try:
            float(text)
        except ValueError:
            return f"value {j + 1} '{text[:20]}' is not a number"
    if float(fields[0]) != generation:
        return (f"generation {fields[0][:20]} where {generation} was expected (rows repeated, "
                f"missing or out of order)")
    return None


def _count_generations(p: Path, rows: int, shapes: dict[str, tuple[int, ...]],
                       cut: list[str], notes: list[str]) -> int:
    """Generations complete in every record file: a stopped run may have written its last
    generation to some files only; any larger disagreement is damage and raises."""
    complete = {GENERATIONS: rows}
    started = {GENERATIONS: rows + len(cut)}
    for name, shape in shapes.items():
        block = 8 * int(np.prod(shape))
        if (p / name).exists() and not (p / name).is_file():
            raise RunError(f"{p / name}: not a file (a raw record of the run is expected)")
        try:
            size = (p / name).stat().st_size if (p / name).exists() else 0
        except OSError as exc:
            raise RunError(f"{p / name}: cannot read ({_reason(exc)})") from None
        complete[name] = size // block
        started[name] = -(-size // block)
    low = min(complete, key=complete.__getitem__)
    high = max(started, key=started.__getitem__)
    count = complete[low]
    if started[high] - count > 1:
        raise RunError(f"{p / low}: {count} complete generations recorded, but {high} holds "
                       f"{started[high]}: the records disagree by more than the one generation "
                       f"a stopped run leaves unfinished (damaged or cut files)")
    if started[high] > count:
        why = cut + [f"cut in {n}" for n in shapes if complete[n] < started[n]]
        why += [f"not in {n}" for n in started if started[n] == count]
        notes.append(f"generation {count + 1} is incomplete ({', '.join(why)}; the run "
                     f"stopped while writing it): left out")
    return count
