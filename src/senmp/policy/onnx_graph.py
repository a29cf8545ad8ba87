"""A policy document as an ONNX model: the recurrent step as one graph, the state explicit.

Inputs ``observation`` (``(B, *shape)`` float64; ``(B,)`` int64 for a one-hot observation),
``v`` and ``y`` (``(B, n)`` float64: action potentials and outputs); outputs ``action``,
``outputs`` (the output neurons), ``v_next`` and ``y_next``. Feed ``v_next``/``y_next`` back
as ``v``/``y`` at the next step; zeros start an episode (docs/policy.md). The graph does the
program's slots in order; each edge slot is one dense ``y @ Wᵀ`` (its edges only), so its sums
run in another order than the compiled kernel's row loops: actions agree within 1e-6 (tested),
not bit for bit. The whole document is kept in the model's metadata (``senmp-policy``), so
``senmp.policy.load_policy`` reads an ``.onnx`` file as well. Built with the ``onnx`` package's
helper API (the optional ``onnx`` extra).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from senmp._optional import require
from senmp.policy import ONNX_METADATA_KEY, PolicyError, to_json

OPSET = 17
IR_VERSION = 8
"""ONNX IR version of the written model (onnxruntime >= 1.17 reads it)."""


class _Graph:
    """Nodes and constants of the graph under construction."""

    def __init__(self, onnx: Any) -> None:
        self.onnx = onnx
        self.helper = onnx.helper
        self.nodes: list[Any] = []
        self.inits: list[Any] = []
        self.count = 0

    def name(self, stem: str) -> str:
        self.count += 1
        return f"{stem}_{self.count}"

    def const(self, value: Any, stem: str = "c", dtype: Any = np.float64) -> str:
        name = self.name(stem)
        self.inits.append(self.onnx.numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, kind: str, *inputs: str, stem: str | None = None, **attrs: Any) -> str:
        out = self.name(stem or kind.lower())
        self.nodes.append(self.helper.make_node(kind, list(inputs), [out], **attrs))
        return out

    def where_range(self, mask: np.ndarray, a: str, b: str) -> str:
        """``a`` on the neurons of ``mask``, ``b`` elsewhere."""
        return self.op("Where", self.const(mask, "mask", bool), a, b)


def _columns(g: _Graph, x: str, start: int, stop: int) -> str:
    return g.op("Slice", x, g.const([start], "s", np.int64), g.const([stop], "e", np.int64),
                g.const([1], "ax", np.int64))


def _observation(g: _Graph, doc: dict[str, Any], obs: str) -> str:
    """The sensory inputs ``(B, n_sensory)`` of the observation input."""
    segments = doc["observation"]["segments"]
    size = doc["observation"]["size"]
    if any(s["kind"] == "one_hot" for s in segments):
        if len(segments) != 1:
            raise PolicyError("a one-hot observation beside other segments has no ONNX graph")
        s = segments[0]
        k = g.op("Sub", g.op("Unsqueeze", obs, g.const([1], "ax", np.int64)),
                 g.const(s["start"], "start", np.int64))
        hot = g.op("Equal", k, g.const(np.arange(s["n"]), "levels", np.int64))
        return g.op("Cast", hot, to=g.onnx.TensorProto.DOUBLE)
    flat = g.op("Reshape", obs, g.const([-1, size], "shape", np.int64))
    parts, offset = [], 0
    for s in segments:
        x = _columns(g, flat, offset, offset + s["size"])
        offset += s["size"]
        kind = s["kind"]
        if kind == "divide":
            x = g.op("Div", x, g.const(s["divisor"]))
        elif kind == "affine":
            u = g.op("Mul", g.op("Sub", x, g.const(s["centre"])), g.const(s["gain"]))
            lim = s["limit"]
            clipped = g.op("Min", g.op("Max", u, g.const(-lim)), g.const(lim))
            x = g.op("Where", g.const(np.asarray(s["clip"], bool), "clip", bool), clipped, u)
        elif kind == "saturate":
            sat = g.const(s["saturation"])
            x = g.op("Where", g.op("GreaterOrEqual", x, sat), g.const(s["saturated"]),
                     g.op("Div", x, sat))
        elif kind == "proximity":
            contact = g.const(s["contact"])
            near = g.op("Where", g.op("LessOrEqual", x, contact), g.const(1.0),
                        g.op("Div", contact, x))
            x = g.op("Where", g.op("GreaterOrEqual", x, g.const(s["range"])), g.const(0.0),
                     near)
        parts.append(x)
    return parts[0] if len(parts) == 1 else g.op("Concat", *parts, axis=1)


def _function(g: _Graph, fn: str, v: str) -> str:
    if fn == "linear":
        return g.op("Identity", v)
    if fn in ("threshold", "pulsed"):
        return g.op("Cast", g.op("Greater", v, g.const(0.0)), to=g.onnx.TensorProto.DOUBLE)
    if fn == "tanh":
        return g.op("Tanh", v)
    return g.op("Div", g.const(1.0), g.op("Add", g.const(1.0), g.op("Exp", g.op("Neg", v))))


def _step(g: _Graph, net: dict[str, Any], x: str, v: str, y: str) -> tuple[str, str]:
    n, ns, nb = net["neurons"], net["sensory"], net["bias"]
    tau = g.const(net["tau"], "tau")
    weights = {"forward": np.asarray(net["forward"], np.float64),
               "recurrent": np.asarray(net["recurrent"], np.float64)}
    place = np.zeros((ns, n))
    place[np.arange(ns), np.arange(ns)] = 1.0
    x_full = g.op("MatMul", x, g.const(place, "place"), stem="inputs")
    for op, arg in net["program"]:
        if op == "layer":
            layer = net["layers"][arg]
            start, stop, fn = layer["start"], layer["stop"], layer["function"]
            ranges = [(start, stop)]
            if layer["input"]:
                v = g.op("Add", v, x_full)
                ranges = [(start, ns), (ns + nb, stop)]
            for a, b in ranges:
                if b <= a:
                    continue
                mask = np.zeros(n, bool)
                mask[a:b] = True
                y = g.where_range(mask, _function(g, fn, v), y)
                decayed = g.op("Mul", v, tau)
                if fn == "pulsed":
                    decayed = g.op("Where", g.op("Greater", v, g.const(0.0)), g.const(0.0),
                                   decayed)
                v = g.where_range(mask, decayed, v)
            if layer["input"] and nb:
                mask = np.zeros(n, bool)
                mask[ns:ns + nb] = True
                y = g.where_range(mask, g.const(1.0), y)
            continue
        w = np.zeros((n, n))
        for r0, r1, c0, c1 in arg:
            w[r0:r1, c0:c1] = weights[op][r0:r1, c0:c1]
        v = g.op("Add", v, g.op("MatMul", y, g.const(w.T, op)))
    return v, y


def _action(g: _Graph, act: dict[str, Any], out: str) -> tuple[str, Any]:
    """The action output and its element type."""
    tp = g.onnx.TensorProto
    kind = act["kind"]

    def col(k: int) -> str:
        return g.op("Squeeze", _columns(g, out, k, k + 1), g.const([1], "ax", np.int64))

    if kind == "outputs":
        return g.op("Identity", out), tp.DOUBLE
    if kind == "argmax":
        best = g.op("ArgMax", out, axis=1, keepdims=0)
        return g.op("Add", best, g.const(act["start"], "start", np.int64)), tp.INT64
    if kind == "box":
        lo, hi = np.asarray(act["low"]), np.asarray(act["high"])
        y_low, y_high = act["y_low"], act["y_high"]
        u = g.op("Min", g.op("Max", out, g.const(y_low)), g.const(y_high))
        a = g.op("Add", g.const(lo), g.op("Div", g.op("Mul", g.op("Sub", u, g.const(y_low)),
                                                      g.const(hi - lo)),
                                          g.const(y_high - y_low)))
        a = g.op("Min", g.op("Max", a, g.const(lo)), g.const(hi))
        a = g.op("Reshape", a, g.const([-1, *act["shape"]], "shape", np.int64))
        dtype = np.dtype(act["dtype"])
        onnx_type = g.helper.np_dtype_to_tensor_dtype(dtype)
        return g.op("Cast", a, to=onnx_type), onnx_type
    if kind in ("bang_bang", "continuous_force"):
        m, mid = act["magnitude"], act["midpoint"]
        y0 = col(0)
        if kind == "bang_bang":
            other = col(1) if act["outputs"] == 2 else g.const(mid)
            plus = g.op("GreaterOrEqual", y0, other)
            return g.op("Where", plus, g.const(m), g.const(-m)), tp.DOUBLE
        if act["outputs"] == 2:
            drive = g.op("Div", g.op("Sub", y0, col(1)), g.const(2.0 * (1.0 - mid)))
        else:
            drive = g.op("Div", g.op("Sub", y0, g.const(mid)), g.const(1.0 - mid))
        drive = g.op("Mul", g.const(act["gain"]), drive)
        force = g.op("Mul", g.const(m), g.op("Max", g.const(-1.0),
                                              g.op("Min", g.const(1.0), drive)))
        floor = act["min_force"]
        raised = g.op("Where", g.op("GreaterOrEqual", force, g.const(0.0)), g.const(floor),
                      g.const(-floor))
        small = g.op("Less", g.op("Abs", force), g.const(floor))
        return g.op("Where", small, raised, force), tp.DOUBLE
    # wheels
    if act["outputs"] == 2:
        left, right = col(0), col(1)
    else:
        left, right = g.op("Sub", col(0), col(1)), g.op("Sub", col(2), col(3))
    top = g.const(act["top_speed"])
    speeds = []
    for side in (left, right):
        clipped = g.op("Min", g.const(1.0), g.op("Max", g.const(-1.0), side))
        speeds.append(g.op("Unsqueeze", g.op("Mul", clipped, top), g.const([1], "ax", np.int64)))
    return g.op("Concat", *speeds, axis=1), tp.DOUBLE


def to_onnx(document: dict[str, Any]) -> bytes:
    """The serialised ONNX model of a policy document (see the module docstring)."""
    onnx = require("onnx", "writing an .onnx policy")
    helper, tp = onnx.helper, onnx.TensorProto
    g = _Graph(onnx)
    net = document["network"]
    n = net["neurons"]
    one_hot = any(s["kind"] == "one_hot" for s in document["observation"]["segments"])
    shape = document["observation"]["shape"]
    obs_info = (helper.make_tensor_value_info("observation", tp.INT64, ["B"]) if one_hot
                else helper.make_tensor_value_info("observation", tp.DOUBLE, ["B", *shape]))
    x = _observation(g, document, "observation")
    v, y = _step(g, net, x, "v", "y")
    out = _columns(g, y, net["outputs"][0], net["outputs"][1])
    action, action_type = _action(g, document["action"], out)
    for src, dst in ((action, "action"), (out, "outputs"), (v, "v_next"), (y, "y_next")):
        g.nodes.append(helper.make_node("Identity", [src], [dst]))
    act_shape = {"outputs": [net["outputs"][1] - net["outputs"][0]], "argmax": [],
                 "box": document["action"].get("shape"), "bang_bang": [],
                 "continuous_force": [], "wheels": [2]}[document["action"]["kind"]]
    graph = helper.make_graph(
        g.nodes, "senmp_policy_step",
        [obs_info, helper.make_tensor_value_info("v", tp.DOUBLE, ["B", n]),
         helper.make_tensor_value_info("y", tp.DOUBLE, ["B", n])],
        [helper.make_tensor_value_info("action", action_type, ["B", *act_shape]),
         helper.make_tensor_value_info("outputs", tp.DOUBLE,
                                       ["B", net["outputs"][1] - net["outputs"][0]]),
         helper.make_tensor_value_info("v_next", tp.DOUBLE, ["B", n]),
         helper.make_tensor_value_info("y_next", tp.DOUBLE, ["B", n])],
        initializer=g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="senmp", ir_version=IR_VERSION,
                              doc_string=document.get("description", ""))
    helper.set_model_props(model, {ONNX_METADATA_KEY: to_json(document)})
    onnx.checker.check_model(model)
    return bytes(model.SerializeToString())
