"""An evolved controller outside its run: the policy file and its plain-NumPy runtime.

A *policy document* (schema ``senmp-policy/1``, docs/policy.md) holds everything one network
needs to act: its program (layers, slots, node functions, τ, the weights of eq. 6.1 already
computed, the reset rule ``resetactionpotential``), the task's observation mapping (a list of
segments: scaling, running-normalisation statistics frozen at the exported generation, one-hot,
sonar normalisation) and its action mapping (argmax, a Box's range, a bang-bang or continuous
force, wheel speeds), and the provenance of the run it came from. ``senmp.run.export`` writes
it as ``.json``, ``.npz`` or ``.onnx``; :func:`load_policy` reads any of the three.

:class:`Policy` runs it with NumPy alone (no Numba, no compiled kernel, nothing of senmp
above its errors): the step performs the compiled kernel's floating-point operations in its
order, with ``math.tanh``/``math.exp`` (the C library's, as the kernel calls them) for the node
functions, so its actions are the run's bit for bit. This module imports only the standard
library, NumPy and :mod:`senmp.errors`/:mod:`senmp._optional`.
"""

from __future__ import annotations

import copy
import io
import json
import math
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from senmp.errors import SenmpError

SCHEMA = "senmp-policy/1"
"""The schema this version writes and reads (docs/policy.md)."""
SCHEMA_PREFIX = "senmp-policy/"
FUNCTIONS = ("linear", "threshold", "tanh", "logistic", "pulsed")
"""The node functions (Appendix A), in the order of the network program's codes."""
OPS = ("layer", "forward", "recurrent")
SUFFIXES = (".json", ".npz", ".onnx")
ONNX_METADATA_KEY = "senmp-policy"
"""The metadata entry of an ``.onnx`` file that holds the whole policy document (JSON)."""
NPZ_ARRAYS = ("forward", "recurrent", "tau")
"""The network's arrays an ``.npz`` file stores as arrays (the rest is its ``document``)."""


class PolicyError(SenmpError, ValueError):
    """A policy file or document that cannot be used, or a call with the wrong observation:
    one line naming the file and what is wrong."""


# -- the mapping vocabulary: what a task describes ----------------------------------------------
OBSERVATION_KINDS = ("identity", "divide", "affine", "saturate", "proximity", "one_hot")
ACTION_KINDS = ("outputs", "argmax", "box", "bang_bang", "continuous_force", "wheels")


def _floats(values: Any) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def identity(size: int, labels: Sequence[str] = ()) -> dict[str, Any]:
    """``size`` observation components fed as they are."""
    return {"kind": "identity", "size": int(size), "labels": list(labels)}


def divide(divisors: Any, labels: Sequence[str] = ()) -> dict[str, Any]:
    """Each component divided by its divisor (the double pole's x/4.8, θ/0.52, …)."""
    d = _floats(divisors)
    return {"kind": "divide", "size": len(d), "divisor": d, "labels": list(labels)}


def affine(centre: Any, gain: Any, clip: Any, limit: float,
           labels: Sequence[str] = ()) -> dict[str, Any]:
    """``(x − centre)·gain``, clipped to ±``limit`` where ``clip`` is true (a Box's bounds onto
    [−1, 1]; running normalisation by frozen mean and 1/sd, clipped)."""
    c, g = _floats(centre), _floats(gain)
    flags = [bool(b) for b in np.asarray(clip, dtype=bool).reshape(-1)]
    return {"kind": "affine", "size": len(c), "centre": c, "gain": g, "clip": flags,
            "limit": float(limit), "labels": list(labels)}


def saturate(size: int, saturation: float, saturated: float,
             labels: Sequence[str] = ()) -> dict[str, Any]:
    """Distances: ``d / saturation`` below ``saturation``, ``saturated`` at or beyond it (the
    sonar normalisation)."""
    return {"kind": "saturate", "size": int(size), "saturation": float(saturation),
            "saturated": float(saturated), "labels": list(labels)}


def proximity(size: int, range_: float, contact: float,
              labels: Sequence[str] = ()) -> dict[str, Any]:
    """Distances: 0 at ``range_`` and beyond, 1 within ``contact``, ``contact / d`` between
    (the infrared sensors)."""
    return {"kind": "proximity", "size": int(size), "range": float(range_),
            "contact": float(contact), "labels": list(labels)}


def one_hot(n: int, start: int = 0) -> dict[str, Any]:
    """One integer observation ``start … start + n − 1`` as ``n`` one-hot inputs."""
    return {"kind": "one_hot", "size": 1, "n": int(n), "start": int(start), "labels": []}


def outputs(n: int) -> dict[str, Any]:
    """The output neurons as they are (``(n,)`` floats)."""
    return {"kind": "outputs", "outputs": int(n)}


def argmax(n: int, start: int = 0) -> dict[str, Any]:
    """The index of the most active of ``n`` outputs (the lowest on ties), plus ``start``."""
    return {"kind": "argmax", "outputs": int(n), "start": int(start)}


def box(low: Any, high: Any, y_low: float, y_high: float, shape: Sequence[int],
        dtype: str) -> dict[str, Any]:
    """Each output's range ``[y_low, y_high]`` (clipped) mapped onto ``[low, high]``."""
    lo, hi = _floats(low), _floats(high)
    return {"kind": "box", "outputs": len(lo), "low": lo, "high": hi, "y_low": float(y_low),
            "y_high": float(y_high), "shape": [int(s) for s in shape], "dtype": str(dtype)}


def bang_bang(n: int, midpoint: float, magnitude: float) -> dict[str, Any]:
    """±``magnitude``: + when output 0 is at least output 1 (or, one output, the midpoint)."""
    return {"kind": "bang_bang", "outputs": int(n), "midpoint": float(midpoint),
            "magnitude": float(magnitude)}


def continuous_force(n: int, midpoint: float, magnitude: float, gain: float,
                     min_force: float) -> dict[str, Any]:
    """``magnitude · clip(gain · drive, ±1)``, at least ``min_force`` in size; the drive is
    ``(y₀ − y₁)/(2(1 − midpoint))`` for two outputs, ``(y₀ − midpoint)/(1 − midpoint)`` for one."""
    return {"kind": "continuous_force", "outputs": int(n), "midpoint": float(midpoint),
            "magnitude": float(magnitude), "gain": float(gain), "min_force": float(min_force)}


def wheels(n: int, top_speed: float) -> dict[str, Any]:
    """Left and right wheel speeds: outputs (2) or output differences (4) clipped to ±1,
    times ``top_speed``."""
    return {"kind": "wheels", "outputs": int(n), "top_speed": float(top_speed)}


@dataclass(frozen=True)
class ControllerIO:
    """What a system says about its controller's inputs and outputs, for an exported policy.

    ``observation``: segments (:func:`identity`, :func:`divide`, :func:`affine`,
    :func:`saturate`, :func:`proximity`, :func:`one_hot`) consuming the observation in order
    and writing the network's sensory inputs; ``observation_shape``: the shape of one
    observation (default: flat); ``action``: one of :func:`outputs`, :func:`argmax`, :func:`box`,
    :func:`bang_bang`, :func:`continuous_force`, :func:`wheels`; ``recurrent``: False when the
    system forces the recurrent weights to 0; ``environment``: what the controller was evolved
    on (for the reader; JSON values); ``description``: one line in words.
    """

    observation: tuple[dict[str, Any], ...]
    action: dict[str, Any]
    environment: dict[str, Any] = field(default_factory=dict)
    recurrent: bool = True
    observation_shape: tuple[int, ...] | None = None
    description: str = ""

    def document(self) -> dict[str, Any]:
        """The ``observation``/``action``/``environment`` parts of a policy document."""
        size = sum(s["size"] for s in self.observation)
        shape = list(self.observation_shape) if self.observation_shape is not None else [size]
        return {"description": self.description,
                "observation": {"size": size, "shape": shape,
                                "segments": copy.deepcopy(list(self.observation))},
                "action": copy.deepcopy(self.action),
                "environment": copy.deepcopy(self.environment)}


# -- the document --------------------------------------------------------------------------------
def network_document(program: tuple, layer_ids: Sequence[str], functions: Sequence[str],
                     forward: np.ndarray, recurrent: np.ndarray, tau: np.ndarray,
                     outputs_: tuple[int, int], reset: bool) -> dict[str, Any]:
    """The ``network`` part of a policy document from a network program
    (``senmp.model.NetworkSpec.program``: ops, blocks, layers, sensory and bias counts) and one
    network's weights ``(n, n)`` and ``tau`` ``(n,)``."""
    ops, blocks, layers, n_sensory, n_bias = program
    steps: list[list[Any]] = []
    for op, a, b in np.asarray(ops).tolist():
        if op == 0:
            steps.append(["layer", int(a)])
        else:
            steps.append([OPS[op], [[int(x) for x in blk] for blk in np.asarray(blocks)[a:b]]])
    return {
        "neurons": int(np.asarray(tau).shape[0]), "sensory": int(n_sensory),
        "bias": int(n_bias),
        "layers": [{"id": str(lid), "start": int(r[0]), "stop": int(r[1]),
                    "function": str(fn), "input": bool(r[3])}
                   for lid, fn, r in zip(layer_ids, functions, np.asarray(layers).tolist(),
                                         strict=True)],
        "program": steps,
        "outputs": [int(outputs_[0]), int(outputs_[1])],
        "reset": bool(reset),
        "tau": _floats(tau),
        "forward": [_floats(row) for row in np.asarray(forward)],
        "recurrent": [_floats(row) for row in np.asarray(recurrent)],
    }


def _fail(source: str, what: str) -> PolicyError:
    return PolicyError(f"{source}: {what}")


def _get(source: str, obj: Any, key: str, kind: Any, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise _fail(source, f"a damaged policy: {where} has no {key!r}")
    value = obj[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, bool) and kind is not bool and kind != (bool,):
        raise _fail(source, f"a damaged policy: {where}.{key} is {value!r}")
    if not isinstance(value, kind):
        raise _fail(source, f"a damaged policy: {where}.{key} is {type(value).__name__}")
    return value


def _array(source: str, value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(source, f"a damaged policy: {where} is not an array of numbers") from None
    if a.shape != shape:
        raise _fail(source, f"a damaged policy: {where} has shape {a.shape}, not {shape}")
    if not np.all(np.isfinite(a)):
        raise _fail(source, f"a damaged policy: {where} holds a non-finite number")
    return a


def check_schema(source: str, doc: Any) -> None:
    """Refuse a document of another schema (or none), in one line naming the file."""
    if not isinstance(doc, dict):
        raise _fail(source, "not a senmp policy (a JSON object with \"schema\" is expected)")
    schema = doc.get("schema")
    if not isinstance(schema, str) or not schema.startswith(SCHEMA_PREFIX):
        raise _fail(source, f"not a senmp policy (schema {schema!r}, expected {SCHEMA!r})")
    if schema != SCHEMA:
        raise _fail(source, f"schema {schema!r}: this senmp reads {SCHEMA!r} (export the run "
                            "again with this version, or use the senmp that wrote it)")


# -- the runtime ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ActionInfo:
    """The action a policy returns: ``kind`` (:data:`ACTION_KINDS`), ``shape`` and ``dtype``
    of one environment's action, ``low``/``high`` where bounded, and a description."""

    kind: str
    shape: tuple[int, ...]
    dtype: str
    low: np.ndarray | None
    high: np.ndarray | None
    description: str


_ACTION_WORDS = {
    "outputs": "the output neurons' values",
    "argmax": "an integer: the index of the most active output",
    "box": "a Box action: each output's range mapped onto the action's bounds",
    "bang_bang": "a force (N): bang-bang",
    "continuous_force": "a force (N): continuous",
    "wheels": "left and right wheel speeds (m/s)",
}


def _libm(fn: Any, x: np.ndarray) -> np.ndarray:
    """``fn`` (``math.tanh``/``math.exp``: the C library's, as the compiled kernel calls it)
    of every element; NumPy's own ``tanh``/``exp`` may differ in the last bit."""
    flat = x.reshape(-1).tolist()
    return np.fromiter(map(fn, flat), dtype=np.float64, count=len(flat)).reshape(x.shape)


def _neg_exp(v: float) -> float:
    try:
        return math.exp(-v)
    except OverflowError:
        return math.inf


def _waves(w: np.ndarray, blocks: list[tuple[int, ...]], n: int
           ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """An edge slot's blocks as padded gathers: ``(rows, weights (R, L), columns (R, L))``
    with each row once per wave (a row of several blocks adds their sums in block order, as
    the kernel does); padding reads column ``n``, a zero, with weight 0."""
    entries = [(k, c0, c1) for r0, r1, c0, c1 in blocks for k in range(r0, r1) if c1 > c0]
    waves: list[list[tuple[int, int, int]]] = []
    for entry in entries:
        later = [i for i, wave in enumerate(waves) if any(e[0] == entry[0] for e in wave)]
        index = later[-1] + 1 if later else 0
        if index == len(waves):
            waves.append([])
        waves[index].append(entry)
    out = []
    for wave in waves:
        width = max(c1 - c0 for _, c0, c1 in wave)
        rows = np.array([k for k, _, _ in wave], dtype=np.int64)
        weights = np.zeros((len(wave), width))
        columns = np.full((len(wave), width), n, dtype=np.int64)
        for r, (k, c0, c1) in enumerate(wave):
            weights[r, : c1 - c0] = w[k, c0:c1]
            columns[r, : c1 - c0] = np.arange(c0, c1)
        out.append((rows, weights, columns))
    return out


SCALAR_WORK = 1000
"""Multiply-adds of a step up to which one environment is stepped on Python floats (faster
than NumPy's per-call overhead for small networks; the same operations either way)."""
_SCALAR_FUNCTIONS = {
    "linear": ["y[k] = v[k]", "v[k] *= tau[k]"],
    "threshold": ["y[k] = 1.0 if v[k] > 0.0 else 0.0", "v[k] *= tau[k]"],
    "tanh": ["y[k] = _tanh(v[k])", "v[k] *= tau[k]"],
    "logistic": ["y[k] = 1.0 / (1.0 + _nexp(v[k]))", "v[k] *= tau[k]"],
    "pulsed": ["if v[k] > 0.0:", "    y[k] = 1.0", "    v[k] = 0.0", "else:", "    y[k] = 0.0",
               "    v[k] *= tau[k]"],
}


def _compile_scalar_step(net: _Network, program: list[tuple[str, Any]]) -> Any:
    """The step of one environment as Python source with the program's bounds and weights
    written in (``repr`` of a float reads back to the same double), on Python floats (IEEE
    doubles, one operation at a time, left to right: the kernel's arithmetic) — several times
    faster than NumPy's calls on rows of one. ``step(v, y, x)`` on lists."""
    lines = ["def step(v, y, x):"]

    def loop(start: int, stop: int, body: list[str]) -> None:
        if stop > start:
            lines.append(f"    for k in range({start}, {stop}):")
            lines.extend("        " + b for b in body)

    ns, nb = net.n_sensory, net.n_bias
    for op, arg in program:
        if op == "layer":
            start, stop, fn, is_input = net.layers[arg]
            body = _SCALAR_FUNCTIONS[fn]
            if is_input:
                loop(start, ns, ["v[k] += x[k]"])
                loop(start, ns, body)
                loop(ns, ns + nb, ["y[k] = 1.0"])
                loop(ns + nb, stop, body)
            else:
                loop(start, stop, body)
            continue
        weights = net._rows[op]
        for r0, r1, c0, c1 in arg:
            for k in range(r0, r1):  # ((0.0 + w_k,c0 y_c0) + …), left to right: the kernel's
                if c1 > c0:
                    terms = " + ".join(f"{weights[k][j]!r} * y[{j}]" for j in range(c0, c1))
                    lines.append(f"    v[{k}] += 0.0 + {terms}")
    lines.append("    return None")
    scope: dict[str, Any] = {"_tanh": math.tanh, "_nexp": _neg_exp, "tau": net._tau,
                             "forward": net._rows["forward"],
                             "recurrent": net._rows["recurrent"]}
    exec(compile("\n".join(lines) + "\n", "<senmp.policy step>", "exec"), scope)  # noqa: S102
    return scope["step"]


class _Network:
    """The network step of a document: the compiled kernel's operations, batched over rows."""

    def __init__(self, source: str, net: dict[str, Any]) -> None:
        where = "network"
        n = _get(source, net, "neurons", int, where)
        self.n = n
        self.n_sensory = _get(source, net, "sensory", int, where)
        self.n_bias = _get(source, net, "bias", int, where)
        if not (n >= 1 and 0 <= self.n_sensory and 0 <= self.n_bias
                and self.n_sensory + self.n_bias <= n):
            raise _fail(source, "a damaged policy: network sizes do not fit")
        self.reset_rule = _get(source, net, "reset", bool, where)
        self.tau = _array(source, _get(source, net, "tau", list | np.ndarray, where), (n,),
                          "network.tau")
        self.forward = _array(source, _get(source, net, "forward", list | np.ndarray, where),
                              (n, n), "network.forward")
        self.recurrent = _array(source, _get(source, net, "recurrent", list | np.ndarray,
                                             where), (n, n), "network.recurrent")
        out = _get(source, net, "outputs", list, where)
        if len(out) != 2 or not all(isinstance(o, int) for o in out) or not (
                0 <= out[0] < out[1] <= n):
            raise _fail(source, "a damaged policy: network.outputs is not [start, stop]")
        self.out = slice(out[0], out[1])
        self.layers: list[tuple[int, int, str, bool]] = []
        for i, la in enumerate(_get(source, net, "layers", list, where)):
            w = f"network.layers[{i}]"
            start, stop = _get(source, la, "start", int, w), _get(source, la, "stop", int, w)
            fn = _get(source, la, "function", str, w)
            if fn not in FUNCTIONS:
                raise _fail(source, f"a damaged policy: {w}.function {fn!r} is not one of "
                                    f"{', '.join(FUNCTIONS)}")
            if not 0 <= start <= stop <= n:
                raise _fail(source, f"a damaged policy: {w} spans {start}..{stop} of {n}")
            self.layers.append((start, stop, fn, _get(source, la, "input", bool, w)))
        self.program: list[tuple[str, Any]] = []
        self._blocks: list[tuple[str, Any]] = []
        for i, step in enumerate(_get(source, net, "program", list, where)):
            w = f"network.program[{i}]"
            if not (isinstance(step, list) and len(step) == 2 and step[0] in OPS):
                raise _fail(source, f"a damaged policy: {w} is not [op, argument]")
            if step[0] == "layer":
                if not (isinstance(step[1], int) and 0 <= step[1] < len(self.layers)):
                    raise _fail(source, f"a damaged policy: {w} names no layer")
                self.program.append(("layer", step[1]))
                self._blocks.append(("layer", step[1]))
                continue
            w_matrix = self.forward if step[0] == "forward" else self.recurrent
            blocks = []
            for blk in step[1] if isinstance(step[1], list) else [None]:
                if not (isinstance(blk, list) and len(blk) == 4
                        and all(isinstance(b, int) for b in blk)
                        and 0 <= blk[0] <= blk[1] <= n and 0 <= blk[2] <= blk[3] <= n):
                    raise _fail(source, f"a damaged policy: {w} holds a block that is not "
                                        f"[row0, row1, col0, col1] within {n} neurons")
                blocks.append(tuple(blk))
            self.program.append((step[0], _waves(w_matrix, blocks, n)))
            self._blocks.append((step[0], blocks))
        self._rows = {"forward": self.forward.tolist(), "recurrent": self.recurrent.tolist()}
        self._tau = self.tau.tolist()
        work = sum((r1 - r0) * (c1 - c0) for op, arg in self._blocks if op != "layer"
                   for r0, r1, c0, c1 in arg)
        #: one environment steps on Python floats where that is faster than NumPy's calls
        self.one = _compile_scalar_step(self, self._blocks) if work <= SCALAR_WORK else None

    def step(self, v: np.ndarray, y: np.ndarray, x: np.ndarray) -> None:
        """One step of every row: ``v``/``y`` ``(B, n)`` in place, ``x`` ``(B, n_sensory)``."""
        ns, nb = self.n_sensory, self.n_bias
        for op, arg in self.program:
            if op == "layer":
                start, stop, fn, is_input = self.layers[arg]
                if is_input:
                    v[:, start:ns] += x[:, start:ns]
                    self._apply(fn, start, ns, v, y)
                    y[:, ns:ns + nb] = 1.0
                    self._apply(fn, ns + nb, stop, v, y)
                else:
                    self._apply(fn, start, stop, v, y)
                continue
            if not arg:
                continue
            y_ext = np.concatenate([y, np.zeros((y.shape[0], 1))], axis=1)
            for rows, weights, columns in arg:
                # acc_k = (((0 + w_k,j0 y_j0) + w_k,j1 y_j1) + …), the kernel's sum in its
                # order (add.accumulate is sequential), padded with 0·0 at the end
                products = weights * y_ext[:, columns]
                acc = np.add.accumulate(products, axis=2)[:, :, -1]
                v[:, rows] += acc

    def _apply(self, fn: str, start: int, stop: int, v: np.ndarray, y: np.ndarray) -> None:
        if stop <= start:
            return
        u = v[:, start:stop]
        tau = self.tau[start:stop]
        if fn == "linear":
            y[:, start:stop] = u
        elif fn == "threshold":
            y[:, start:stop] = np.where(u > 0.0, 1.0, 0.0)
        elif fn == "tanh":
            y[:, start:stop] = _libm(math.tanh, u)
        elif fn == "logistic":
            y[:, start:stop] = 1.0 / (1.0 + _libm(_neg_exp, u))
        else:  # pulsed: leaky integrate-and-fire
            fire = u > 0.0
            y[:, start:stop] = np.where(fire, 1.0, 0.0)
            v[:, start:stop] = np.where(fire, 0.0, u * tau)
            return
        v[:, start:stop] = u * tau


class Policy:
    """An exported controller: ``policy(observation) -> action`` for one environment,
    ``policy.batch(observations) -> actions`` for many, each with its own network state.

    - ``observation_size``: numbers in one observation (``observation_shape`` its shape);
    - ``action``: an :class:`ActionInfo` (kind, shape, dtype, bounds, in words);
    - ``provenance``: the run it came from (directory, seed, generation, network, fitness,
      senmp version, ``config.xml`` text); ``document``: the whole policy document;
    - ``reset()``: a new episode: the network state to rest when the run reset it
      (``resetactionpotential='true'``, ``reset_rule``), else kept, as the run carried it on
      (``reset(force=True)`` always rests it); ``state``/``outputs``: the one-environment
      network state ``(v, y)`` and the last outputs.
    """

    def __init__(self, document: dict[str, Any], source: str = "<policy>") -> None:
        check_schema(source, document)
        self.source = source
        self.document = document
        self._net = _Network(source, _get(source, document, "network", dict, "the policy"))
        obs = _get(source, document, "observation", dict, "the policy")
        self.observation_size = _get(source, obs, "size", int, "observation")
        shape = _get(source, obs, "shape", list, "observation")
        if not all(isinstance(s, int) and s >= 0 for s in shape):
            raise _fail(source, "a damaged policy: observation.shape is not a shape")
        self.observation_shape = tuple(shape)
        self._segments = self._read_segments(_get(source, obs, "segments", list, "observation"))
        self._action = _get(source, document, "action", dict, "the policy")
        self.action = self._read_action(self._action)
        self.provenance: dict[str, Any] = dict(document.get("provenance") or {})
        self.environment: dict[str, Any] = dict(document.get("environment") or {})
        self.description = str(document.get("description", ""))
        n = self._net.n
        # one environment: Python floats for a small network (_Network.one), else rows of one
        self._v: Any = [0.0] * n if self._net.one else np.zeros((1, n))
        self._y: Any = [0.0] * n if self._net.one else np.zeros((1, n))
        self._bv: np.ndarray | None = None
        self._by: np.ndarray | None = None

    # -- reading the mappings --------------------------------------------------------------
    def _read_segments(self, segments: list[Any]) -> list[dict[str, Any]]:
        src, total, inputs = self.source, 0, 0
        out = []
        for i, seg in enumerate(segments):
            w = f"observation.segments[{i}]"
            kind = _get(src, seg, "kind", str, w)
            if kind not in OBSERVATION_KINDS:
                raise _fail(src, f"a damaged policy: {w}.kind {kind!r} is not one of "
                                 f"{', '.join(OBSERVATION_KINDS)}")
            size = _get(src, seg, "size", int, w)
            s = {"kind": kind, "size": size, "offset": total, "input": inputs}
            if kind == "divide":
                s["divisor"] = _array(src, seg.get("divisor"), (size,), f"{w}.divisor")
            elif kind == "affine":
                s["centre"] = _array(src, seg.get("centre"), (size,), f"{w}.centre")
                s["gain"] = _array(src, seg.get("gain"), (size,), f"{w}.gain")
                s["clip"] = np.array(_array(src, seg.get("clip"), (size,), f"{w}.clip"),
                                     dtype=bool)
                s["limit"] = _get(src, seg, "limit", float, w)
            elif kind == "saturate":
                s["saturation"] = _get(src, seg, "saturation", float, w)
                s["saturated"] = _get(src, seg, "saturated", float, w)
            elif kind == "proximity":
                s["range"] = _get(src, seg, "range", float, w)
                s["contact"] = _get(src, seg, "contact", float, w)
            elif kind == "one_hot":
                s["n"] = _get(src, seg, "n", int, w)
                s["start"] = _get(src, seg, "start", int, w)
            total += size
            inputs += s["n"] if kind == "one_hot" else size
            out.append(s)
        if total != self.observation_size:
            raise _fail(src, f"a damaged policy: the segments take {total} observation "
                             f"numbers, observation.size says {self.observation_size}")
        if inputs != self._net.n_sensory:
            raise _fail(src, f"a damaged policy: the segments give {inputs} inputs, the "
                             f"network has {self._net.n_sensory} sensory neurons")
        if int(np.prod(self.observation_shape)) != total:
            raise _fail(src, "a damaged policy: observation.shape does not hold "
                             f"observation.size ({total}) numbers")
        return out

    def _read_action(self, act: dict[str, Any]) -> ActionInfo:
        src, w = self.source, "action"
        kind = _get(src, act, "kind", str, w)
        if kind not in ACTION_KINDS:
            raise _fail(src, f"a damaged policy: action.kind {kind!r} is not one of "
                             f"{', '.join(ACTION_KINDS)}")
        n = _get(src, act, "outputs", int, w)
        have = self._net.out.stop - self._net.out.start
        allowed = {"argmax": (have,), "outputs": (have,), "box": (have,),
                   "bang_bang": (1, 2), "continuous_force": (1, 2), "wheels": (2, 4)}[kind]
        if n != have or n not in allowed:
            raise _fail(src, f"a damaged policy: action {kind!r} reads {n} outputs, the "
                             f"network has {have}")
        low = high = None
        shape: tuple[int, ...]
        if kind == "outputs":
            shape, dtype = (n,), "float64"
        elif kind == "argmax":
            _get(src, act, "start", int, w)
            shape, dtype = (), "int64"
        elif kind == "box":
            low = _array(src, act.get("low"), (n,), "action.low")
            high = _array(src, act.get("high"), (n,), "action.high")
            _get(src, act, "y_low", float, w), _get(src, act, "y_high", float, w)
            shape = tuple(_get(src, act, "shape", list, w))
            dtype = _get(src, act, "dtype", str, w)
            try:
                np.dtype(dtype)
            except TypeError:
                raise _fail(src, f"a damaged policy: action.dtype {dtype!r}") from None
            if int(np.prod(shape)) != n:
                raise _fail(src, "a damaged policy: action.shape does not hold its outputs")
        elif kind in ("bang_bang", "continuous_force"):
            _get(src, act, "midpoint", float, w)
            m = _get(src, act, "magnitude", float, w)
            if kind == "continuous_force":
                _get(src, act, "gain", float, w), _get(src, act, "min_force", float, w)
            shape, dtype = (), "float64"
            low, high = np.array(-m), np.array(m)
        else:
            top = _get(src, act, "top_speed", float, w)
            shape, dtype = (2,), "float64"
            low, high = np.full(2, -top), np.full(2, top)
        return ActionInfo(kind, shape, dtype, low, high, _ACTION_WORDS[kind])

    # -- the interface -----------------------------------------------------------------------
    @property
    def observation_labels(self) -> list[str]:
        """What each observation number is, where the system says so (else ``""``)."""
        labels: list[str] = []
        for seg in self.document["observation"]["segments"]:
            given = list(seg.get("labels") or [])
            labels.extend((given + [""] * seg["size"])[: seg["size"]])
        return labels

    @property
    def reset_rule(self) -> bool:
        """Whether the run reset the network state before every episode
        (``resetactionpotential``)."""
        return self._net.reset_rule

    @property
    def neurons(self) -> int:
        return self._net.n

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(forward, recurrent)`` ``(n, n)``: row receives, column sends (eq. 6.1)."""
        return self._net.forward, self._net.recurrent

    @property
    def tau(self) -> np.ndarray:
        return self._net.tau

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The one-environment state: action potentials and outputs ``(n,)`` (copies)."""
        return np.array(self._v).reshape(-1), np.array(self._y).reshape(-1)

    @state.setter
    def state(self, value: tuple[Any, Any]) -> None:
        v, y = (np.asarray(a, dtype=np.float64) for a in value)
        if v.shape != (self._net.n,) or y.shape != (self._net.n,):
            raise _fail(self.source, f"a network state is two arrays of {self._net.n} numbers")
        if self._net.one:
            self._v, self._y = v.tolist(), y.tolist()
        else:
            self._v, self._y = v[None].copy(), y[None].copy()

    @property
    def outputs(self) -> np.ndarray:
        """The output neurons after the last one-environment call."""
        return self.state[1][self._net.out]

    def reset(self, force: bool = False) -> None:
        """Start new episodes (see the class docstring)."""
        if self._net.reset_rule or force:
            self.state = (np.zeros(self._net.n), np.zeros(self._net.n))
            if self._bv is not None and self._by is not None:
                self._bv[:] = 0.0
                self._by[:] = 0.0

    def __call__(self, observation: Any) -> Any:
        """The action for one observation (a NumPy scalar or array of ``action.shape``)."""
        x = self._observation(observation, batch=False)
        if self._net.one is None:
            return self._act(x, self._v, self._y)[0]
        self._net.one(self._v, self._y, x[0].tolist())
        return self._action_of(np.array([self._y[self._net.out]]))[0]

    def batch(self, observations: Any) -> np.ndarray:
        """Actions ``(B, *action.shape)`` for observations ``(B, *observation_shape)``, one
        network state per row, kept from call to call (:meth:`reset` rests them; a batch of
        another size starts at rest)."""
        x = self._observation(observations, batch=True)
        rows = x.shape[0]
        if self._bv is None or self._by is None or self._bv.shape[0] != rows:
            # a batch of another size: new environments, their networks at rest
            self._bv, self._by = np.zeros((rows, self._net.n)), np.zeros((rows, self._net.n))
        return self._act(x, self._bv, self._by)

    def step_inputs(self, inputs: np.ndarray, v: np.ndarray, y: np.ndarray) -> np.ndarray:
        """One network step from sensory inputs ``(B, n_sensory)`` on the state ``v``/``y``
        ``(B, n)`` (in place); the outputs ``(B, n_outputs)``. For tests and other runtimes."""
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        self._net.step(v, y, x)
        return y[:, self._net.out].copy()

    def inputs(self, observations: Any) -> np.ndarray:
        """The sensory inputs ``(B, n_sensory)`` of a batch of observations."""
        return self._observation(observations, batch=True)

    # -- the mappings ------------------------------------------------------------------------
    def _wrong(self, shape: tuple[int, ...], batch: bool) -> PolicyError:
        want = self.observation_shape
        text = (f"(B, {', '.join(map(str, want))})" if batch and want
                else ("(B,)" if batch else str(want)))
        return _fail(self.source, f"an observation of shape {shape}, this policy takes "
                                  f"{text} ({self.observation_size} number"
                                  f"{'s' if self.observation_size != 1 else ''} each)")

    def _observation(self, observation: Any, batch: bool) -> np.ndarray:
        try:
            a = np.asarray(observation, dtype=np.float64)
        except (TypeError, ValueError):
            raise _fail(self.source, f"an observation of type {type(observation).__name__}, "
                                     "not numbers") from None
        want = self.observation_shape
        if batch:
            if a.ndim < 1 or a.shape[1:] != want and not (
                    a.ndim == 2 and a.shape[1] == self.observation_size):
                raise self._wrong(a.shape, True)
            raw = a.reshape(a.shape[0], self.observation_size)
        else:
            if a.shape != want and a.shape != (self.observation_size,):
                raise self._wrong(a.shape, False)
            raw = a.reshape(1, self.observation_size)
        x = np.zeros((raw.shape[0], self._net.n_sensory))
        for s in self._segments:
            seg = raw[:, s["offset"]:s["offset"] + s["size"]]
            i0 = s["input"]
            kind = s["kind"]
            if kind == "identity":
                x[:, i0:i0 + s["size"]] = seg
            elif kind == "divide":
                x[:, i0:i0 + s["size"]] = seg / s["divisor"]
            elif kind == "affine":
                u = (seg - s["centre"]) * s["gain"]
                lim = s["limit"]
                x[:, i0:i0 + s["size"]] = np.where(s["clip"], np.minimum(np.maximum(u, -lim),
                                                                         lim), u)
            elif kind == "saturate":
                sat = s["saturation"]
                with np.errstate(invalid="ignore"):
                    x[:, i0:i0 + s["size"]] = np.where(seg >= sat, s["saturated"], seg / sat)
            elif kind == "proximity":
                rng, contact = s["range"], s["contact"]
                with np.errstate(divide="ignore", invalid="ignore"):
                    near = np.where(seg <= contact, 1.0, contact / seg)
                x[:, i0:i0 + s["size"]] = np.where(seg >= rng, 0.0, near)
            else:  # one_hot
                k = seg[:, 0] - s["start"]
                ok = (k == np.floor(k)) & (k >= 0) & (k < s["n"])
                if not np.all(ok):
                    bad = float(seg[~ok][0, 0])
                    raise _fail(self.source, f"the observation {bad:g} is not an integer "
                                             f"{s['start']}..{s['start'] + s['n'] - 1}")
                x[np.arange(x.shape[0]), i0 + k.astype(np.int64)] = 1.0
        return x

    def _act(self, x: np.ndarray, v: np.ndarray, y: np.ndarray) -> np.ndarray:
        self._net.step(v, y, x)
        return self._action_of(y[:, self._net.out])

    def _action_of(self, out: np.ndarray) -> np.ndarray:
        """The actions of output rows ``(B, n_outputs)``."""
        a = self._action
        kind = a["kind"]
        if kind == "outputs":
            return out.copy()
        if kind == "argmax":
            return (np.argmax(out, axis=1) + a["start"]).astype(np.int64)
        if kind == "box":
            lo, hi = np.asarray(a["low"]), np.asarray(a["high"])
            y_low, y_high = a["y_low"], a["y_high"]
            u = np.minimum(np.maximum(out, y_low), y_high)
            act = lo + (u - y_low) * (hi - lo) / (y_high - y_low)
            act = np.minimum(np.maximum(act, lo), hi)
            return act.astype(a["dtype"]).reshape(out.shape[0], *a["shape"])
        if kind == "bang_bang":
            m, mid = a["magnitude"], a["midpoint"]
            if a["outputs"] == 2:
                return np.where(out[:, 0] >= out[:, 1], m, -m) + (out[:, 0] + out[:, 1]) * 0.0
            return np.where(out[:, 0] >= mid, m, -m) + out[:, 0] * 0.0
        if kind == "continuous_force":
            mid = a["midpoint"]
            if a["outputs"] == 2:
                drive = (out[:, 0] - out[:, 1]) / (2.0 * (1.0 - mid))
            else:
                drive = (out[:, 0] - mid) / (1.0 - mid)
            drive = a["gain"] * drive
            force = a["magnitude"] * np.maximum(-1.0, np.minimum(1.0, drive))
            small = np.abs(force) < a["min_force"]
            force = np.where(small, np.where(force >= 0.0, a["min_force"], -a["min_force"]),
                             force)
            return np.where(np.isfinite(drive), force, np.nan)
        # wheels
        if a["outputs"] == 2:
            left, right = out[:, 0], out[:, 1]
        else:
            left, right = out[:, 0] - out[:, 1], out[:, 2] - out[:, 3]
        top = a["top_speed"]
        left = np.minimum(1.0, np.maximum(-1.0, left))
        right = np.minimum(1.0, np.maximum(-1.0, right))
        return np.stack([left * top, right * top], axis=1)

    def __repr__(self) -> str:
        return (f"<Policy {self.source}: {self.observation_size} observations -> "
                f"{self.action.kind}, {self._net.n} neurons>")


# -- files ---------------------------------------------------------------------------------------
def to_json(document: dict[str, Any]) -> str:
    """The document as JSON text (floats written exactly: they read back bit for bit), an
    object's keys one per line, a list of numbers on one line, a matrix one row a line."""
    return _dumps(document, "") + "\n"


def _scalar(value: Any) -> bool:
    return not isinstance(value, (dict, list, tuple))


def _dumps(value: Any, indent: str) -> str:
    inner = indent + "  "
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(str(k))}: {_dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, (list, tuple)):
        if all(_scalar(v) for v in value):
            return json.dumps(list(value), allow_nan=False)
        rows = [inner + _dumps(v, inner) for v in value]
        return "[\n" + ",\n".join(rows) + "\n" + indent + "]"
    return json.dumps(value, allow_nan=False)


def to_npz(document: dict[str, Any]) -> bytes:
    """The document as ``.npz`` bytes: the network's arrays as float64 arrays, the rest as the
    JSON text ``document``."""
    doc = copy.deepcopy(document)
    net = doc["network"]
    arrays = {k: np.asarray(net.pop(k), dtype=np.float64) for k in NPZ_ARRAYS}
    buffer = io.BytesIO()
    arrays["document"] = np.array(json.dumps(doc, allow_nan=False))
    np.savez(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


def _read_json(source: str, data: bytes) -> dict[str, Any]:
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = f" (line {exc.lineno})" if isinstance(exc, json.JSONDecodeError) else ""
        raise _fail(source, f"a damaged policy file: not JSON{line}") from None
    check_schema(source, doc)
    return doc  # type: ignore[no-any-return]


def _read_npz(source: str, data: bytes) -> dict[str, Any]:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if "document" not in z.files:
                raise _fail(source, "not a senmp policy (no 'document' in the .npz file)")
            doc = _read_json(source, str(z["document"]).encode())
            net = _get(source, doc, "network", dict, "the policy")
            for key in NPZ_ARRAYS:
                if key not in z.files:
                    raise _fail(source, f"a damaged policy file: no array {key!r}")
                net[key] = np.array(z[key], dtype=np.float64)
    except PolicyError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise _fail(source, f"a damaged policy file: not a readable .npz ({exc})") from None
    return doc


def _read_onnx(source: str, data: bytes) -> dict[str, Any]:
    from senmp._optional import require

    onnx = require("onnx", "reading an .onnx policy")
    try:
        model = onnx.load_model_from_string(data)
    except Exception as exc:  # protobuf's DecodeError and the like
        raise _fail(source, f"a damaged policy file: not a readable ONNX model "
                            f"({type(exc).__name__})") from None
    meta = {p.key: p.value for p in model.metadata_props}
    if ONNX_METADATA_KEY not in meta:
        raise _fail(source, f"not a senmp policy (no {ONNX_METADATA_KEY!r} metadata in the "
                            "ONNX model)")
    return _read_json(source, meta[ONNX_METADATA_KEY].encode())


def read_document(path: str | Path) -> dict[str, Any]:
    """The policy document of a ``.json``, ``.npz`` or ``.onnx`` file (:class:`PolicyError`
    naming the file if it is missing, damaged or of another schema)."""
    p = Path(path)
    source = str(p)
    if p.suffix not in SUFFIXES:
        raise _fail(source, f"a policy file ends in {', '.join(SUFFIXES)}, not "
                            f"{p.suffix or 'no suffix'!r}")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise _fail(source, "no such policy file") from None
    except IsADirectoryError:
        raise _fail(source, "a directory, not a policy file") from None
    except OSError as exc:
        raise _fail(source, f"cannot read ({exc.strerror or exc})") from None
    if p.suffix == ".json":
        return _read_json(source, data)
    if p.suffix == ".npz":
        return _read_npz(source, data)
    return _read_onnx(source, data)


def load_policy(path: str | Path) -> Policy:
    """The :class:`Policy` of a policy file (``.json``, ``.npz`` or ``.onnx``).

    A run directory is exported first: ``senmp.load_policy(run)`` (``senmp.run.export``)
    takes the champion of the best generation.
    """
    p = Path(path)
    if p.is_dir():
        raise _fail(str(p), "a directory: senmp.load_policy(run_directory) exports a run's "
                            "champion; senmp.policy.load_policy reads a policy file")
    return Policy(read_document(p), str(p))


__all__ = [
    "ACTION_KINDS", "OBSERVATION_KINDS", "SCHEMA", "ActionInfo", "ControllerIO", "Policy",
    "PolicyError", "affine", "argmax", "bang_bang", "box", "check_schema", "continuous_force",
    "divide", "identity", "load_policy", "network_document", "one_hot", "outputs", "proximity",
    "read_document", "saturate", "to_json", "to_npz", "wheels",
]
