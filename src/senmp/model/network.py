"""The network described by ``<neuralnetwork>``: neuron order, edges and the slot program.

Neurons are ordered input (sensory, then bias), hidden layers in document order, output
(thesis §6.2.1). Every connection between two layers is a dense block of the ``(n, n)`` weight
matrices (row = receiving neuron, column = sending neuron), so one step of the network is a
short program of layer updates and block multiply-adds that the compiled kernel runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from senmp.config.types import NetworkConfig

FUNCTION_CODES = {"linear": 0, "threshold": 1, "tanh": 2, "logistic": 3, "pulsed": 4}
OP_LAYER, OP_FORWARD, OP_RECURRENT = 0, 1, 2
KIND_INPUT, KIND_HIDDEN, KIND_OUTPUT, KIND_BIAS = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class NetworkSpec:
    """Structure of one network: sizes, edge masks and the compiled-kernel program.

    ``program`` is ``(ops, blocks, layers, n_sensory, n_bias)``:
    - ``ops`` ``(k, 3)`` int64 rows ``(op, a, b)``: ``OP_LAYER`` applies layer ``a``'s node
      function; ``OP_FORWARD``/``OP_RECURRENT`` add the blocks ``a:b`` of ``Wf``/``Wr``;
    - ``blocks`` ``(m, 4)`` int64 rows ``(row0, row1, col0, col1)``: ``v[row0:row1] +=
      W[row0:row1, col0:col1] @ y[col0:col1]``;
    - ``layers`` ``(L, 4)`` int64 rows ``(start, stop, function code, is_input)``.
    """

    config: NetworkConfig
    n: int
    n_sensory: int
    n_bias: int
    layer_ids: tuple[str, ...]
    layer_start: tuple[int, ...]
    layer_stop: tuple[int, ...]
    layer_kind: np.ndarray
    layer_index: np.ndarray
    forward_mask: np.ndarray
    recurrent_mask: np.ndarray
    program: tuple[np.ndarray, np.ndarray, np.ndarray, int, int]

    @property
    def step(self) -> Callable:
        """The compiled step specialised to this network: ``step(wf, wr, tau, v, y, inputs)``.

        Same arithmetic as :func:`senmp.model.kernel.network_step`, about twice as fast. An
        episode loop calls it as the global ``step`` of its kernel module: :meth:`kernels`.
        """
        from senmp.model.codegen import compiled_step

        return compiled_step(self.program)

    def kernels(self, template: str) -> ModuleType:
        """The kernels of the module ``template`` compiled with this network's step, cached on
        disk once per machine (:func:`senmp.model.codegen.kernel_module`)."""
        from senmp.model.codegen import kernel_module

        return kernel_module(template, self.program)

    @property
    def output_slice(self) -> slice:
        return slice(self.layer_start[-1], self.layer_stop[-1])

    @property
    def n_outputs(self) -> int:
        return self.layer_stop[-1] - self.layer_start[-1]

    @classmethod
    def from_config(cls, net: NetworkConfig) -> NetworkSpec:
        ids = tuple(la.id for la in net.layers)
        sizes = [la.size + (net.biasnodes if la.type == "input" else 0) for la in net.layers]
        stops = tuple(int(s) for s in np.cumsum(sizes))
        starts = tuple(s - z for s, z in zip(stops, sizes, strict=True))
        n = stops[-1]
        n_sensory = net.layers[0].size
        kind = np.empty(n, dtype=np.int64)
        index = np.empty(n, dtype=np.int64)
        codes = {"input": KIND_INPUT, "hidden": KIND_HIDDEN, "output": KIND_OUTPUT}
        for i, la in enumerate(net.layers):
            kind[starts[i] : stops[i]] = codes[la.type]
            index[starts[i] : stops[i]] = i
        kind[n_sensory : n_sensory + net.biasnodes] = KIND_BIAS
        pos = {lid: i for i, lid in enumerate(ids)}

        fmask = np.zeros((n, n), dtype=bool)
        rmask = np.zeros((n, n), dtype=bool)
        # slot -> list of ops; within a slot, blocks of one matrix are grouped
        slot_blocks: dict[tuple[int, int], list[tuple[int, int, int, int]]] = {}
        for c in net.connections:
            s = pos[c.source]
            for fn, slot in zip(c.functions, c.times, strict=True):
                for t_id in c.targets:
                    t = pos[t_id]
                    if fn == "forward":  # source s sends, target t receives
                        block = (starts[t], stops[t], starts[s], stops[s])
                        op = OP_FORWARD
                        fmask[starts[t] : stops[t], starts[s] : stops[s]] = True
                    else:  # feedback: target t sends back into source s
                        block = (starts[s], stops[s], starts[t], stops[t])
                        op = OP_RECURRENT
                        rmask[starts[s] : stops[s], starts[t] : stops[t]] = True
                    slot_blocks.setdefault((slot, op), []).append(block)
        np.fill_diagonal(fmask, False)
        np.fill_diagonal(rmask, False)

        events: list[tuple[int, int, int | list]] = []
        for i, la in enumerate(net.layers):
            events.append((la.time, OP_LAYER, i))
        for (slot, op), blocks in slot_blocks.items():
            others = [b for (s2, o2), bl in slot_blocks.items() if o2 == op and s2 != slot
                      for b in bl]
            events.append((slot, op, _merge_blocks(n, blocks, others)))
        events.sort(key=lambda e: (e[0], e[1], e[2] if isinstance(e[2], int) else 0))
        ops: list[tuple[int, int, int]] = []
        all_blocks: list[tuple[int, int, int, int]] = []
        for _, op, payload in events:
            if op == OP_LAYER:
                assert isinstance(payload, int)
                ops.append((OP_LAYER, payload, 0))
            else:
                first = len(all_blocks)
                assert isinstance(payload, list)
                all_blocks.extend(payload)
                ops.append((op, first, len(all_blocks)))
        layers = np.array(
            [(starts[i], stops[i], FUNCTION_CODES[la.function], int(la.type == "input"))
             for i, la in enumerate(net.layers)], dtype=np.int64,
        )
        program = (
            np.array(ops, dtype=np.int64).reshape(-1, 3),
            np.array(all_blocks, dtype=np.int64).reshape(-1, 4),
            layers,
            n_sensory,
            net.biasnodes,
        )
        return cls(
            config=net, n=n, n_sensory=n_sensory, n_bias=net.biasnodes, layer_ids=ids,
            layer_start=starts, layer_stop=stops, layer_kind=kind, layer_index=index,
            forward_mask=fmask, recurrent_mask=rmask, program=program,
        )


def _block_mask(n: int, blocks: list[tuple[int, int, int, int]]) -> np.ndarray:
    mask = np.zeros((n, n), dtype=bool)
    for r0, r1, c0, c1 in blocks:
        mask[r0:r1, c0:c1] = True
    return mask


def _merge_blocks(
    n: int, blocks: list[tuple[int, int, int, int]], others: list[tuple[int, int, int, int]]
) -> list[tuple[int, int, int, int]]:
    """Fewer, larger blocks covering the same edges, for a faster kernel.

    Rows with the same span of sending columns are grouped; the span may cover non-edges
    (their weights are zero) but never an edge that another slot of the same matrix carries.
    """
    mine, theirs = _block_mask(n, blocks), _block_mask(n, others)
    merged: list[tuple[int, int, int, int]] = []
    for row in range(n):
        cols = np.flatnonzero(mine[row])
        if cols.size == 0:
            continue
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        if merged and merged[-1][1] == row and merged[-1][2:] == (c0, c1):
            merged[-1] = (merged[-1][0], row + 1, c0, c1)
        else:
            merged.append((row, row + 1, c0, c1))
    if any(theirs[r0:r1, c0:c1].any() for r0, r1, c0, c1 in merged):
        return blocks
    return merged
