"""A run's network as a controller file (``senmp export``; docs/policy.md).

:func:`export_document` reads a run directory through :func:`senmp.run.load_run`, picks a
generation (``best``: the one whose champion has the highest fitness, the earliest on ties)
and a network (``champion``: the highest fitness of that generation, the lowest index on
ties), computes its weights (eq. 6.1) as its task does, and asks the system for its
observation and action mapping (``SystemSpec.controller``), with the recorded extras of the
generations before the exported one (the running normalisation a Gymnasium run froze for it).
:func:`write_policy` writes the document by suffix, :func:`load_policy` gives the
:class:`senmp.policy.Policy` of a run directory or of a policy file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from senmp._atomic import atomic_write_bytes
from senmp.config.systems import spec_of
from senmp.config.types import Config
from senmp.errors import RunError, SenmpError
from senmp.model.genome import TAU
from senmp.model.network import NetworkSpec
from senmp.model.weights import lateral_weights
from senmp.policy import (
    SCHEMA,
    SUFFIXES,
    Policy,
    network_document,
    read_document,
    to_json,
    to_npz,
)
from senmp.policy import load_policy as load_policy_file
from senmp.run.records import CONFIG, ENSEMBLES, RunRecord, load_run

BEST = "best"
CHAMPION = "champion"


def _fitness(record: RunRecord) -> np.ndarray:
    """The fitness ``(G, N)`` with networks of non-finite genes or fitness at −inf."""
    return np.where(record.finite_networks(), np.asarray(record.fitness, dtype=np.float64),
                    -np.inf)


def choose(record: RunRecord, generation: int | str = BEST,
           network: int | str = CHAMPION) -> tuple[int, int]:
    """The generation (from 1) and the network (from 0) to export, or a :class:`RunError`
    naming the run directory."""
    path = record.path
    count = len(record.fitness)
    if count == 0:
        raise RunError(f"{path}: the run has no evaluated generation to export")
    fitness = _fitness(record)
    if generation == BEST:
        g = int(np.argmax(fitness.max(axis=1))) + 1
    elif isinstance(generation, int) and not isinstance(generation, bool):
        if not 1 <= generation <= count:
            raise RunError(f"{path}: generation {generation} is not recorded (the run has "
                           f"generations 1..{count})")
        g = generation
    else:
        raise RunError(f"{path}: the generation is a number from 1 or 'best', not "
                       f"{generation!r}")
    size = fitness.shape[1]
    if network == CHAMPION:
        i = int(np.argmax(fitness[g - 1]))
    elif isinstance(network, int) and not isinstance(network, bool):
        if not 0 <= network < size:
            raise RunError(f"{path}: network {network} is not in the ensemble (networks "
                           f"0..{size - 1})")
        i = network
    else:
        raise RunError(f"{path}: the network is an index from 0 or 'champion', not "
                       f"{network!r}")
    if not np.isfinite(fitness[g - 1, i]):
        raise RunError(f"{path / ENSEMBLES}: generation {g}, network {i} has non-finite genes "
                       "or fitness; it cannot be exported")
    return g, i


def _history(record: RunRecord, before: int) -> Any:
    """``history(key)``: the recorded extra ``key`` over generations ``1..before`` (an array,
    possibly empty), None if the run does not record it."""
    def history(key: str) -> np.ndarray | None:
        shape = record.block_shapes.get(f"{key}.f64")
        if shape is None:
            return None
        if before == 0:
            return np.zeros((0, *shape))
        log = record.log(key)
        return None if log is None else np.asarray(log[:before])
    return history


def genome_document(config: Config, genome: np.ndarray, history: Any = None,
                    provenance: dict[str, Any] | None = None) -> dict[str, Any]:
    """The policy document of one genome ``(n, 6)`` of ``config``'s network on its system;
    ``history(key)`` gives the recorded extras of earlier generations (default: none)."""
    spec = NetworkSpec.from_config(config.network)
    genome = np.ascontiguousarray(genome, dtype=np.float64)
    if genome.shape != (spec.n, 6):
        raise SenmpError(f"a genome of this network has shape {(spec.n, 6)}, got "
                         f"{genome.shape}")
    system = spec_of(config)
    io = system.controller_io(config, spec, history or (lambda key: None))
    wf, wr = lateral_weights(spec, genome[None])
    forward, recurrent = wf[0], wr[0] if io.recurrent else np.zeros_like(wr[0])
    if not (np.isfinite(forward).all() and np.isfinite(recurrent).all()
            and np.isfinite(genome).all()):
        raise SenmpError("the network's genes or weights are not finite; it cannot be "
                         "exported")
    net = network_document(spec.program, spec.layer_ids,
                           [la.function for la in spec.config.layers], forward, recurrent,
                           genome[:, TAU], (spec.output_slice.start, spec.output_slice.stop),
                           config.senmp.resetactionpotential)
    return {"schema": SCHEMA, **io.document(), "network": net,
            "provenance": {"system": system.tag, **(provenance or {})}}


def export_document(run: str | Path | RunRecord, generation: int | str = BEST,
                    network: int | str = CHAMPION) -> dict[str, Any]:
    """The policy document (schema ``senmp-policy/1``) of one network of a run directory."""
    from senmp import __version__

    record = run if isinstance(run, RunRecord) else load_run(run)
    g, i = choose(record, generation, network)
    config = record.config
    try:
        config_text = (record.path / CONFIG).read_text()
    except OSError as exc:
        raise RunError(f"{record.path / CONFIG}: cannot read ({exc.strerror or exc})") from None
    fitness = np.asarray(record.fitness[g - 1], dtype=np.float64)
    provenance = {
        "run": str(record.path.resolve()), "seed": record.summary.get("seed", config.senmp.seed),
        "generation": g, "network": i, "fitness": float(fitness[i]),
        "champion": bool(i == int(np.argmax(_fitness(record)[g - 1]))),
        "generations_recorded": len(record.fitness), "senmp_version": __version__,
        "config_xml": config_text,
    }
    try:
        return genome_document(config, record.ensembles[g - 1, i], _history(record, g - 1),
                               provenance)
    except SenmpError as exc:
        if isinstance(exc, RunError) or type(exc) is not SenmpError:
            raise
        raise RunError(f"{record.path}: generation {g}, network {i}: {exc}") from None


def policy_bytes(document: dict[str, Any], suffix: str) -> bytes:
    """The file contents of ``document`` for a ``.json``, ``.npz`` or ``.onnx`` file."""
    if suffix == ".json":
        return to_json(document).encode()
    if suffix == ".npz":
        return to_npz(document)
    if suffix == ".onnx":
        from senmp.policy.onnx_graph import to_onnx

        return to_onnx(document)
    raise SenmpError(f"a policy file ends in {', '.join(SUFFIXES)}, not {suffix or 'nothing'!r}")


def write_policy(document: dict[str, Any], path: str | Path) -> Path:
    """Write ``document`` to ``path`` by its suffix, atomically; the path."""
    p = Path(path)
    if p.suffix not in SUFFIXES:
        raise SenmpError(f"{p}: a policy file ends in {', '.join(SUFFIXES)}, not "
                         f"{p.suffix or 'no suffix'!r}")
    data = policy_bytes(document, p.suffix)
    if not p.parent.is_dir():
        raise SenmpError(f"{p}: no directory {p.parent} to write it in")
    atomic_write_bytes(p, data)
    return p


def export(run: str | Path, out: str | Path | None = None, generation: int | str = BEST,
           network: int | str = CHAMPION) -> tuple[Path, dict[str, Any]]:
    """Export one network of ``run`` to ``out`` (default ``<run name>-policy.json`` in the
    working directory). ``run`` may also be a policy file, written again as ``out`` (e.g. a
    ``.json`` file as ``.onnx``)."""
    if Path(run).is_file() or Path(run).suffix in SUFFIXES and not Path(run).is_dir():
        if generation != BEST or network != CHAMPION:
            raise SenmpError(f"{run}: a policy file is one network already (--generation and "
                             "--network choose one of a run directory)")
        if out is None:
            raise SenmpError(f"{run}: give --out, the file to write this policy as")
        document = read_document(run)
        Policy(document, str(run))  # refuse a damaged document before writing anything
        return write_policy(document, out), document
    document = export_document(run, generation, network)
    target = Path(out) if out is not None else Path(f"{Path(run).resolve().name}-policy.json")
    return write_policy(document, target), document


def policy_config(policy: Policy) -> Config:
    """The configuration of the run a policy came from (its provenance's ``config.xml``), for
    what needs the run's task (``senmp play``, ``senmp drive``); one line when it has none."""
    from senmp.config.loader import loads_config

    text = policy.provenance.get("config_xml")
    if not isinstance(text, str) or not text.strip():
        raise SenmpError(f"{policy.source}: the policy has no provenance.config_xml, the run's "
                         "configuration this needs (export it from its run directory)")
    return loads_config(text, f"{policy.source} (provenance.config_xml)")


def load_policy(path_or_run: str | Path, generation: int | str = BEST,
                network: int | str = CHAMPION) -> Policy:
    """The :class:`~senmp.policy.Policy` of a policy file (``.json``, ``.npz``, ``.onnx``), or
    of a run directory's network (default: the champion of the best generation)."""
    p = Path(path_or_run)
    if p.is_dir():
        document = export_document(p, generation, network)
        where = document["provenance"]
        return Policy(document, f"{p} (generation {where['generation']}, network "
                                f"{where['network']})")
    return load_policy_file(p)
