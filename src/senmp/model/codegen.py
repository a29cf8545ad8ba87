"""Network steps specialised to one network's structure.

:func:`senmp.model.kernel.network_step` interprets a program whose loop bounds are only known at
run time. Writing the same program out with its bounds as constants lets the compiler unroll and
vectorise the loops, which roughly doubles the speed of a small network. The specialised step
performs exactly the same floating-point operations in the same order as the interpreter, so both
give bit-identical results (tested).
"""

from __future__ import annotations

import linecache
from collections.abc import Callable

import numpy as np
from numba import njit

from senmp.model.network import OP_FORWARD, OP_LAYER

_FUNCTION_LINES = {
    0: ["y[k] = v[k]", "v[k] *= tau[k]"],
    1: ["y[k] = 1.0 if v[k] > 0.0 else 0.0", "v[k] *= tau[k]"],
    2: ["y[k] = math.tanh(v[k])", "v[k] *= tau[k]"],
    3: ["y[k] = 1.0 / (1.0 + math.exp(-v[k]))", "v[k] *= tau[k]"],
    4: ["if v[k] > 0.0:", "    y[k] = 1.0", "    v[k] = 0.0", "else:", "    y[k] = 0.0",
        "    v[k] *= tau[k]"],
}
_CACHE: dict[bytes, Callable] = {}


def _loop(lines: list[str], start: int, stop: int, body: list[str]) -> None:
    if stop > start:
        lines.append(f"    for k in range({start}, {stop}):")
        lines.extend("        " + b for b in body)


def step_source(program: tuple) -> str:
    """Python source of ``step(wf, wr, tau, v, y, inputs)`` for one program."""
    ops, blocks, layers, n_sensory, n_bias = program
    lines = ["def step(wf, wr, tau, v, y, inputs):"]
    for op, a, b in ops:
        if op == OP_LAYER:
            start, stop, func, is_input = (int(x) for x in layers[a])
            body = _FUNCTION_LINES[func]
            if is_input:
                _loop(lines, start, n_sensory, ["v[k] += inputs[k]"])
                _loop(lines, start, n_sensory, body)
                _loop(lines, n_sensory, n_sensory + n_bias, ["y[k] = 1.0"])
                _loop(lines, n_sensory + n_bias, stop, body)
            else:
                _loop(lines, start, stop, body)
        else:
            w = "wf" if op == OP_FORWARD else "wr"
            for r0, r1, c0, c1 in blocks[a:b]:
                _loop(lines, int(r0), int(r1), [
                    "acc = 0.0",
                    f"for j in range({int(c0)}, {int(c1)}):",
                    f"    acc += {w}[k, j] * y[j]",
                    "v[k] += acc",
                ])
    lines.append("    return None")
    return "\n".join(lines) + "\n"


def compiled_step(program: tuple) -> Callable:
    """The ``@njit`` step specialised to ``program`` (memoised per process)."""
    key = b"".join(np.ascontiguousarray(a).tobytes() + b"|" for a in program[:3])
    key += f"{program[3]},{program[4]}".encode()
    fn = _CACHE.get(key)
    if fn is None:
        source = step_source(program)
        filename = f"<senmp-step-{len(_CACHE)}>"
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
        namespace: dict = {"math": __import__("math")}
        exec(compile(source, filename, "exec"), namespace)  # noqa: S102 - our own generated code
        fn = njit(namespace["step"])
        _CACHE[key] = fn
    return fn
