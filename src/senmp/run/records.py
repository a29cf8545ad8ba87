"""The run directory: what a run leaves behind, written so that a crash loses nothing.

Per evaluated generation the run appends its blocks to ``ensembles.f64`` and ``fitness.f64``
(raw float64, C order) and a row to ``generations.csv`` (``\\n`` line endings), then replaces
``checkpoint.npz`` atomically. The checkpoint says how many generations count: on resume, rows
and blocks written after it are cut off, so the files always agree with the checkpoint. One
process at a time owns a directory (:class:`~senmp.run.lock.DirectoryLock`); a write that fails
(disk full, file-size limit, permissions) is a :class:`RunError` saying that the run can be
resumed, and leaves the directory as its last checkpoint describes it.

The owner remembers the identity (device, inode), size and modification time of every file it
wrote and checks them, and its lock, before each write: a record removed, replaced, cut or
written to by another process, a lost ``.lock`` or a moved directory stops the run with one
line before it writes anything more. Readers (:func:`load_run`) of a directory whose owner is
alive take the generations complete in every record and counted by the checkpoint.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import secrets
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from senmp.config import Config, config_to_xml, load_config, loads_config
from senmp.config.xmltree import Node, parse_xml
from senmp.errors import ConfigError, RunError, advice
from senmp.model.genome import population_sha256
from senmp.model.network import NetworkSpec
from senmp.run.lock import LOCK_FILE, DirectoryLock, owner_alive

CONFIG = "config.xml"
GENERATIONS = "generations.csv"
ENSEMBLES = "ensembles.f64"
FITNESS = "fitness.f64"
RECORDS = "records.json"
CHECKPOINT = "checkpoint.npz"
SUMMARY = "summary.json"
BASE_COLUMNS = ("generation", "evaluations", "best_fitness", "mean_fitness", "min_fitness",
                "mean_diameter")
LOGS = {"node_outputs": "node_outputs.f64", "action_potentials": "action_potentials.f64"}
CHECKPOINT_KEYS = ("search_header", "run_header", "task_header")
ATOMIC_FILES = (CONFIG, GENERATIONS, RECORDS, CHECKPOINT, SUMMARY)
"""Files of a run directory replaced atomically, through a temporary ``.NAME.<12 hex>``."""
_TEMPORARY = re.compile(
    r"\.(" + "|".join(map(re.escape, ATOMIC_FILES)) + r")\.[0-9a-f]{12}")


def resume_remedy(path: Path) -> str:
    """How to resume the run in ``path``, as a command line or as Python (the caller's)."""
    return advice(f"senmp resume {path}", f"Run.resume({str(path)!r})")


def log_file(name: str) -> str:
    """File of a per-generation log: the node logs by their thesis names, others by key."""
    return LOGS.get(name, f"{name}.f64")


def _temp_file(path: Path) -> tuple[int, Path]:
    """A new, exclusive file beside ``path``, created with mode 0o666 less the umask (as
    ``open`` would create ``path`` itself) without touching the process's umask."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue


def atomic_write_bytes(path: Path, data: bytes) -> os.stat_result:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half;
    the written file's ``stat`` (what its writer may later check it against).

    (Atomic against a crash of the process; no fsync, which would cost more than a whole XOR
    generation.)
    """
    fd, tmp = _temp_file(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            written = os.fstat(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return written


def atomic_write_text(path: Path, text: str) -> os.stat_result:
    return atomic_write_bytes(path, text.encode())


_Identity = tuple[int, int, int, int]  # st_dev, st_ino, st_size, st_mtime_ns


def _identity(st: os.stat_result) -> _Identity:
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


class _Changed(Exception):
    """A record that is not as its writer left it (how, in words)."""


def _append_bytes(path: Path, data: bytes, seen: _Identity | None) -> os.stat_result:
    """Append ``data`` to ``path``, the very file ``seen`` describes (a new file if ``seen``
    is None); the file's ``stat`` after (every record append goes through here)."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CLOEXEC
    try:
        fd = os.open(path, flags if seen else flags | os.O_CREAT | os.O_EXCL, 0o666)
    except FileNotFoundError:
        raise _Changed("was removed") from None
    except FileExistsError:
        raise _Changed("appeared, written by another process") from None
    with os.fdopen(fd, "wb") as fh:
        change = _change(seen, os.fstat(fd)) if seen else None
        if change:
            raise _Changed(change)
        fh.write(data)
        fh.flush()
        return os.fstat(fd)


def _change(seen: _Identity, st: os.stat_result) -> str | None:
    """How the file now ``st`` differs from the one its writer left (None: not at all)."""
    now = _identity(st)
    if now[:2] != seen[:2]:
        return "was replaced by another file"
    if now[2] != seen[2]:
        return (f"changed size ({now[2]:,} bytes where this run left {seen[2]:,}: cut or "
                f"written to by another process)")
    if now[3] != seen[3]:
        return "was written to by another process"
    return None


def _csv_line(values: list[Any]) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue().encode()


class RunDirectory:
    """Writer of one run directory; :meth:`create` and :meth:`open` take its lock, which
    :meth:`close` gives back."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.lock: DirectoryLock | None = None
        self._seen: dict[str, _Identity] = {}  # file -> as this owner last left it

    @classmethod
    def create(cls, path: str | Path, config: Config) -> RunDirectory:
        """A new run directory for ``config`` (which must carry its seed), owned by this
        process; missing parent directories are created."""
        out = cls(path)
        with out._failing("cannot create the run directory"):
            if out.path.exists() and not out.path.is_dir():
                raise RunError(f"{out.path}: exists and is not a directory ("
                               f"{advice('--out', 'out=')} names the run directory to create)")
            if out.path.exists() and out._entries():
                out._refuse_not_empty()
            out.path.mkdir(parents=True, exist_ok=True)
        out.acquire()
        try:
            if out._entries():  # filled by another process since we looked
                out._refuse_not_empty()
            with out._failing(f"cannot write {CONFIG}"):
                out._seen[CONFIG] = _identity(
                    atomic_write_text(out.path / CONFIG, config_to_xml(config)))
        except BaseException:
            out.close()
            raise
        return out

    @classmethod
    def open(cls, path: str | Path) -> RunDirectory:
        """An existing run directory, owned by this process (for resuming it)."""
        out = cls(path)
        with out._failing("cannot read the run directory"):
            if not out.path.is_dir():
                what = "is not a directory" if out.path.exists() else "no such run directory"
                raise RunError(f"{out.path}: {what}")
            if not (out.path / CONFIG).is_file():
                raise RunError(f"{out.path}: not a run directory (no {CONFIG})")
        out.acquire()
        try:
            with out._failing("cannot remove stale temporary files", resumable=True):
                out._remove_temporaries()
        except BaseException:
            out.close()
            raise
        return out

    def _remove_temporaries(self) -> None:
        """Remove the temporary files of atomic writes that a killed owner left (only names
        this module makes, only while owning the directory)."""
        assert self.lock is not None
        with os.scandir(self.path) as entries:
            for entry in entries:
                if _TEMPORARY.fullmatch(entry.name) and entry.is_file(follow_symlinks=False):
                    os.unlink(entry.path)

    def acquire(self) -> None:
        """Own the directory (:class:`RunError` naming the holder's pid if another process
        does)."""
        if self.lock is None:
            self.lock = DirectoryLock(self.path).acquire()

    def close(self) -> None:
        """Give up ownership of the directory (idempotent)."""
        lock, self.lock = self.lock, None
        if lock is not None:
            lock.release()

    def _entries(self) -> list[Path]:
        return [e for e in self.path.iterdir() if e.name != LOCK_FILE]

    def _refuse_not_empty(self) -> None:
        if (self.path / LOCK_FILE).exists():
            with DirectoryLock(self.path):  # a directory in use: name its owner
                pass
        another = advice("choose another --out", "choose another out=")
        hint = (advice(f"resume it with 'senmp resume {self.path}' or {another}",
                       f"resume it with Run.resume({str(self.path)!r}) or "
                       f"exist_ok='resume', or {another}")
                if (self.path / CONFIG).exists() else another)
        raise RunError(f"{self.path}: the directory exists and is not empty ({hint})")

    @contextlib.contextmanager
    def _failing(self, what: str, name: str | None = None,
                 resumable: bool = False) -> Iterator[None]:
        """Turn an ``OSError`` inside into one :class:`RunError` line."""
        try:
            yield
        except OSError as exc:
            where = self.path / name if name else self.path
            reason = exc.strerror or type(exc).__name__
            tail = (f"; the directory still agrees with its last checkpoint: resume with: "
                    f"{resume_remedy(self.path)}" if resumable else "")
            raise RunError(f"{where}: {what} ({reason}){tail}") from None

    def config(self) -> Config:
        return load_config(self.path / CONFIG)

    # -- per generation ----------------------------------------------------------------------
    def append(self, row: dict[str, float], population: np.ndarray, fitness: np.ndarray,
               logs: dict[str, np.ndarray] | None = None) -> None:
        """Append one evaluated generation (before the checkpoint that makes it count)."""
        self.verify()
        blocks = {ENSEMBLES: population, FITNESS: fitness}
        blocks.update({log_file(k): arr for k, arr in (logs or {}).items()})
        if RECORDS in self._seen:  # a run recorded by a version that recorded fewer extras
            indexed = self._block_shapes()  # resumes with those: its records stay whole
            blocks = {name: arr for name, arr in blocks.items() if name in indexed}
        else:  # first, so that a cut-back knows every block file
            shapes = {name: list(np.shape(arr)) for name, arr in blocks.items()}
            with self._failing("cannot write", RECORDS, resumable=True):
                self._seen[RECORDS] = _identity(atomic_write_text(
                    self.path / RECORDS,
                    json.dumps({"dtype": "float64", "order": "C", "block_shapes": shapes},
                               indent=2)))
        for name, arr in blocks.items():
            with self._failing("cannot append", name, resumable=True):
                self._append(name, np.ascontiguousarray(arr, dtype=np.float64).tobytes())
        with self._failing("cannot append", GENERATIONS, resumable=True):
            header = b"" if GENERATIONS in self._seen else _csv_line(list(row))
            self._append(GENERATIONS, header + _csv_line([_fmt(v) for v in row.values()]))

    def _append(self, name: str, data: bytes) -> None:
        try:
            st = _append_bytes(self.path / name, data, self._seen.get(name))
        except _Changed as exc:
            raise self._lost(name, str(exc)) from None
        self._seen[name] = _identity(st)

    # -- the directory is still the one this owner locked --------------------------------------
    def verify(self) -> None:
        """Raise :class:`RunError` (one line) if the directory, its lock or a file this owner
        wrote is no longer as it left them: removed, replaced, moved, cut or written to."""
        if self.lock is not None:
            try:
                self.lock.verify()
            except RunError as exc:
                raise RunError(f"{exc}; {self._stopped()}") from None
        for name, seen in self._seen.items():
            try:
                st = os.stat(self.path / name)
            except FileNotFoundError:
                raise self._lost(name, "was removed") from None
            except OSError as exc:
                raise self._lost(name, f"cannot be checked ({exc.strerror})") from None
            change = _change(seen, st)
            if change:
                raise self._lost(name, change)

    def _lost(self, name: str, what: str) -> RunError:
        return RunError(f"{self.path / name}: {what} under the running run; "
                        f"{self._stopped()}")

    def _stopped(self) -> str:
        return (f"the run stopped without writing more: its records agree with its last "
                f"checkpoint wherever they now are (resume with: {resume_remedy(self.path)}, "
                f"once the directory is whole and no other process owns it)")

    def take_stock(self) -> None:
        """Remember the record files as they are now (after a resume has cut them back): the
        owner checks them against this before each write."""
        names = (CONFIG, GENERATIONS, RECORDS, CHECKPOINT, SUMMARY, ENSEMBLES, FITNESS,
                 *self._block_shapes())
        with self._failing("cannot read the records", resumable=True):
            for name in dict.fromkeys(names):
                try:
                    self._seen[name] = _identity(os.stat(self.path / name))
                except FileNotFoundError:
                    self._seen.pop(name, None)

    def _block_shapes(self) -> dict[str, list[int]]:
        rec = self.path / RECORDS
        if not rec.exists():
            return {}
        try:
            shapes = json.loads(rec.read_text())["block_shapes"]
            return {str(k): [int(d) for d in v] for k, v in shapes.items()}
        except (ValueError, KeyError, TypeError, AttributeError):
            raise RunError(f"{rec}: unreadable records index; the run cannot be "
                           f"resumed") from None

    def _csv_lines(self) -> list[bytes]:
        """The complete lines of ``generations.csv`` (a partial last line is not one)."""
        csv_path = self.path / GENERATIONS
        if not csv_path.exists():
            return []
        lines = csv_path.read_bytes().splitlines(keepends=True)
        return lines if not lines or lines[-1].endswith(b"\n") else lines[:-1]

    def recorded_generations(self) -> int:
        """How many whole generations every record file holds."""
        with self._failing("cannot read the records"):
            counts = [max(0, len(self._csv_lines()) - 1)]
            for name, shape in self._block_shapes().items():
                p = self.path / name
                size = p.stat().st_size if p.exists() else 0
                counts.append(size // (max(1, int(np.prod(shape))) * 8))
        return min(counts)

    def truncate(self, generations: int) -> None:
        """Cut records back to the first ``generations`` generations (resume after a crash)."""
        with self._failing("cannot cut the records back", resumable=True):
            self._truncate(generations)
        self.take_stock()

    def _truncate(self, generations: int) -> None:
        shapes = self._block_shapes()
        if generations == 0:
            for name in (GENERATIONS, RECORDS, ENSEMBLES, FITNESS, *LOGS.values(), *shapes):
                (self.path / name).unlink(missing_ok=True)
            return
        for name, shape in shapes.items():
            size = int(np.prod(shape)) * 8 * generations
            p = self.path / name
            if p.exists() and p.stat().st_size > size:
                with open(p, "r+b") as fh:
                    fh.truncate(size)
        csv_path = self.path / GENERATIONS
        if csv_path.exists():
            data = csv_path.read_bytes()
            lines = data.splitlines(keepends=True)[: generations + 1]
            if sum(map(len, lines)) < len(data):  # bytes kept as written: one line ending
                atomic_write_bytes(csv_path, b"".join(lines))

    # -- checkpoint and summary --------------------------------------------------------------
    def write_checkpoint(self, search: dict[str, Any], run: dict[str, Any],
                         task: dict[str, Any], config: str | None = None) -> None:
        """Replace the checkpoint (after the generation's records are written): the search's
        state (its header and every array as ``search__<name>``), the run's state and the
        task's, in one ``.npz`` without pickle; ``config`` is the resolved configuration
        (``config_to_xml``) that resume checks against."""
        arrays: dict[str, Any] = {
            "search_header": np.array(search["header"]),
            "run_header": np.array(json.dumps(run)),
        }
        for key, value in search.items():
            if key != "header":
                arrays[f"search__{key}"] = _numeric(value, f"search state {key!r}")
        if config is not None:
            arrays["config"] = np.array(config)
        scalars = {}
        for key, value in task.items():
            if isinstance(value, np.ndarray):
                arrays[f"task__{key}"] = value
            else:
                scalars[key] = value
        arrays["task_header"] = np.array(json.dumps(scalars))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        self.verify()
        with self._failing("cannot write", CHECKPOINT, resumable=True):
            self._seen[CHECKPOINT] = _identity(
                atomic_write_bytes(self.path / CHECKPOINT, buf.getvalue()))

    def has_checkpoint(self) -> bool:
        return (self.path / CHECKPOINT).exists()

    def read_checkpoint(
        self,
    ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], str | None]:
        """Search state, run state, task state and the stored configuration (``None`` in
        checkpoints of older versions)."""
        p = self.path / CHECKPOINT
        if not p.exists():
            raise RunError(f"{self.path}: no {CHECKPOINT} (not a run directory, or the run "
                           f"stopped before its first generation was evaluated)")
        try:
            with np.load(p, allow_pickle=False) as z:
                missing = [k for k in CHECKPOINT_KEYS if k not in z.files]
                if missing:
                    raise RunError(f"{p}: checkpoint without {', '.join(missing)}; the run "
                                   f"cannot be resumed from it")
                search: dict[str, Any] = {"header": str(z["search_header"])}
                for key in z.files:
                    if key.startswith("search__"):
                        search[key[8:]] = z[key]
                if "search_population" in z.files:  # the format before search__ arrays
                    search["population"] = z["search_population"]
                run = json.loads(str(z["run_header"]))
                task: dict[str, Any] = json.loads(str(z["task_header"]))
                config = str(z["config"]) if "config" in z.files else None
                for key in z.files:
                    if key.startswith("task__"):
                        task[key[6:]] = z[key]
        except RunError:
            raise
        except Exception as exc:  # any damage: truncated, foreign or garbled file
            reason = type(exc).__name__ if "pickle" in str(exc) else str(exc)
            raise RunError(f"{p}: unreadable checkpoint, not one written by senmp ({reason}); "
                           f"the run cannot be resumed from it") from None
        if not isinstance(run, dict) or not isinstance(task, dict):
            raise RunError(f"{p}: unreadable checkpoint (headers are not JSON objects); the "
                           f"run cannot be resumed from it")
        return search, run, task, config

    def write_summary(self, summary: dict[str, Any]) -> None:
        self.verify()
        with self._failing("cannot write", SUMMARY, resumable=True):
            self._seen[SUMMARY] = _identity(
                atomic_write_text(self.path / SUMMARY, json.dumps(summary, indent=2) + "\n"))

    def check_config(self, stored: str) -> Config:
        """The configuration in ``config.xml``, if it resolves to ``stored`` (the one the run
        started with); else a :class:`RunError` naming the first changed attribute."""
        current = self.config()
        try:
            before = loads_config(stored, f"{self.path / CHECKPOINT} (stored configuration)")
        except ConfigError as exc:
            raise RunError(f"{self.path / CHECKPOINT}: damaged stored configuration "
                           f"({exc}); the run cannot be resumed from it") from None
        old, new = config_to_xml(before), config_to_xml(current)
        if old != new:
            new_run = f"Run(load_config({str(self.path / CONFIG)!r}), out=NEW)"
            raise RunError(f"{first_change(old, new, self.path / CONFIG)}; a run resumes "
                           f"only the configuration it started with (start a new run from "
                           f"the edited file with: "
                           f"{advice(f'senmp run {self.path / CONFIG} --out NEW', new_run)})")
        return current


def _preorder(node: Node) -> Iterator[Node]:
    yield node
    for child in node.children:
        yield from _preorder(child)


def first_change(old_xml: str, new_xml: str, source: Path) -> str:
    """``FILE:LINE: <element> attribute 'a' changed 'x' -> 'y'`` for the first difference
    between two resolved configurations (``config_to_xml`` texts); the line is ``source``'s."""
    old_nodes = list(_preorder(parse_xml("<old>", old_xml.encode())))
    new_nodes = list(_preorder(parse_xml("<new>", new_xml.encode())))
    seen: dict[str, int] = {}
    for a, b in zip(old_nodes, new_nodes, strict=False):
        if a.tag != b.tag:
            return f"{_where(source, b.tag, seen.get(b.tag, 0), None)}: <{a.tag}> became <{b.tag}>"
        index = seen.get(b.tag, 0)
        seen[b.tag] = index + 1
        for name in (*a.attrs, *(k for k in b.attrs if k not in a.attrs)):
            x, y = a.attrs.get(name), b.attrs.get(name)
            if x != y:
                return (f"{_where(source, b.tag, index, name)}: attribute '{name}' of "
                        f"<{b.tag}> changed {_quote(x)} -> {_quote(y)}")
    if len(old_nodes) != len(new_nodes):
        extra = (new_nodes if len(new_nodes) > len(old_nodes) else old_nodes)[
            min(len(old_nodes), len(new_nodes))]
        verb = "added" if len(new_nodes) > len(old_nodes) else "removed"
        return f"{source}: <{extra.tag}> {verb}"
    return f"{source}: the configuration changed"  # pragma: no cover - texts differ somewhere


def _where(source: Path, tag: str, index: int, attr: str | None) -> str:
    """``source:LINE`` of the ``index``-th ``<tag>`` (and its attribute) in the file."""
    try:
        nodes = [n for n in _preorder(parse_xml(source)) if n.tag == tag]
    except ConfigError:  # pragma: no cover - the file loaded a moment ago
        return str(source)
    if index >= len(nodes):
        return str(source)
    node = nodes[index]
    return f"{source}:{node.attr_lines.get(attr, node.line) if attr else node.line}"


def _quote(value: str | None) -> str:
    if value is None:
        return "(absent)"
    return repr(value if len(value) <= 40 else value[:37] + "...")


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
    """Read a run directory (finished, stopped or running) written by :class:`RunDirectory`.

    It holds the generations complete in every record and counted by the checkpoint. While
    a process owns the directory that is a snapshot of the run so far (records a step ahead
    of one another are the owner at work). Without an owner, a run stopped while writing a
    generation leaves that generation in some files and not in others: it is left out (and
    said in ``notes``). Any other damage, a file that does not fit the configuration, or a
    summary that does not fit the records, raises :class:`RunError` naming the file (and
    line) in one line.
    """
    p = Path(path)
    _check_run_directory(p)
    config = load_config(p / CONFIG)
    spec = NetworkSpec.from_config(config.network)
    notes: list[str] = []
    cut: list[str] = []
    counted = _checkpoint_generation(p)  # first: the records are written before it
    generations = _read_generations(p / GENERATIONS, cut)
    shapes = _read_block_shapes(p, config.senmp.configs, spec.n)
    count = _count_generations(p, len(generations.get("generation", [])), shapes, cut, notes,
                               counted)
    generations = {k: v[:count] for k, v in generations.items()}
    ens = _read_blocks(p, ENSEMBLES, count, shapes[ENSEMBLES])
    fit = _read_blocks(p, FITNESS, count, shapes[FITNESS])
    summary = _read_summary(p / SUMMARY)
    if summary:
        _check_summary(p / SUMMARY, summary, config, generations, ens)
    return RunRecord(path=p, config=config, spec=spec, summary=summary,
                     generations=generations,
                     ensembles=ens if ens is not None else np.zeros((0, *shapes[ENSEMBLES])),
                     fitness=fit if fit is not None else np.zeros((0, *shapes[FITNESS])),
                     notes=notes, block_shapes=shapes)


def _checkpoint_generation(p: Path) -> int | None:
    """The generation the checkpoint counts (None without a readable checkpoint: readers do
    not need one, resume checks it)."""
    path = p / CHECKPOINT
    try:
        with np.load(path, allow_pickle=False) as z:
            generation = json.loads(str(z["run_header"])).get("generation")
    except Exception:  # missing, damaged or foreign: the records alone say
        return None
    return generation if type(generation) is int and generation >= 0 else None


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


def _check_summary(path: Path, summary: dict[str, Any], config: Config,
                   generations: dict[str, np.ndarray], ensembles: np.ndarray | None) -> None:
    """Refuse a summary that does not describe these records: a finished run writes it after
    its last generation's records and checkpoint, so each field follows from them."""
    remedy = "remove it to read the run as unfinished"

    def bad(what: str) -> RunError:
        return RunError(f"{path}: {what}; {remedy}")

    g = len(generations.get("generation", []))
    evals = generations.get("evaluations")
    n = summary.get("generations")
    if n is not None and n != g:
        raise bad(f"'generations' is {n:,}, but the records hold {g:,}")
    e = summary.get("evaluations")
    if e is not None and evals is not None and e != (int(evals[-1]) if g else 0):
        raise bad(f"'evaluations' is {e:,}, but generations.csv ends at "
                  f"{int(evals[-1]) if g else 0:,}")
    sg, se = summary.get("solved_generation"), summary.get("solved_evaluations")
    if sg is not None and not 1 <= sg <= g:
        raise bad(f"'solved_generation' is {sg:,}, but the run has generations 1–{g:,}")
    if "solved" in summary:
        solved = summary["solved"]
        if type(solved) is not bool:
            raise bad(f"'solved' must be true or false, got {json.dumps(solved)[:40]}")
        if "solved_generation" in summary and solved != (sg is not None):
            raise bad(f"'solved' is {json.dumps(solved)} but 'solved_generation' is "
                      f"{json.dumps(sg)}")
    if se is not None:
        if sg is None:
            raise bad(f"'solved_evaluations' is {se:,} but no 'solved_generation'")
        if evals is not None:
            lo, hi = (int(evals[sg - 2]) if sg > 1 else 0), int(evals[sg - 1])
            if not lo < se <= hi:
                raise bad(f"'solved_evaluations' is {se:,}, but generation {sg:,} holds "
                          f"evaluations {lo + 1:,}–{hi:,}")
    epochs = summary.get("epochs")
    if epochs is not None and (type(epochs) is not int or epochs < g):
        raise bad(f"'epochs' is {json.dumps(epochs)[:40]}, but the run has {g:,} generations")
    expected = {"seed": config.senmp.seed, "population_size": config.senmp.configs,
                "system": config.system.tag, "method": config.senmp.method}
    for key, value in expected.items():
        if value is not None and summary.get(key, value) != value:
            raise bad(f"'{key}' is {json.dumps(summary[key])[:40]}, but {CONFIG} gives "
                      f"{json.dumps(value)}")
    best = summary.get("best_fitness")
    column = generations.get("best_fitness")
    if best is not None and column is not None and g:
        top = float(np.max(column))
        if (not isinstance(best, (int, float)) or isinstance(best, bool)
                or not (best == top or math.isclose(best, top, rel_tol=1e-12))):
            raise bad(f"'best_fitness' is {json.dumps(best)[:40]}, but the best in "
                      f"generations.csv is {top!r}")
    milestones = summary.get("milestones")
    if milestones is not None:
        if not isinstance(milestones, dict):
            raise bad("'milestones' must be an object")
        for name, first in milestones.items():
            if first is not None and (type(first) is not int or not 1 <= first <= g):
                raise bad(f"milestone '{str(name)[:40]}' at generation "
                          f"{json.dumps(first)[:40]}, but the run has generations 1–{g:,}")
    digest = summary.get("final_population_sha256")
    if digest is not None and ensembles is not None and g:
        if digest != population_sha256(ensembles[-1]):
            raise bad(f"'final_population_sha256' is not the hash of the last ensemble in "
                      f"{ENSEMBLES}")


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
                       cut: list[str], notes: list[str], counted: int | None = None) -> int:
    """Generations complete in every record file and counted by the checkpoint.

    A stopped run may have written its last generation to some files only, or not yet
    checkpointed it; a running one (a process owns the directory) writes them one after the
    other. Any larger disagreement in a directory nobody owns is damage and raises.
    """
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
    beyond = counted is not None and count > counted
    if (started[high] > count or beyond) and owner_alive(p):
        return min(count, counted) if counted is not None else count  # the run so far
    if started[high] - count > 1:
        raise RunError(f"{p / low}: {count} complete generations recorded, but {high} holds "
                       f"{started[high]}: the records disagree by more than the one generation "
                       f"a stopped run leaves unfinished (damaged or cut files)")
    if started[high] > count:
        why = cut + [f"cut in {n}" for n in shapes if complete[n] < started[n]]
        why += [f"not in {n}" for n in started if started[n] == count]
        notes.append(f"generation {count + 1} is incomplete ({', '.join(why)}; the run "
                     f"stopped while writing it): left out")
    if counted is not None and count > counted:
        which = (f"generation {count}" if count == counted + 1
                 else f"generations {counted + 1}–{count}")
        notes.append(f"{which} recorded but not counted by {CHECKPOINT} (the run stopped "
                     f"before its checkpoint; a resume cuts it off): left out")
        count = counted
    return count
