"""Thesis XML (Appendix A) to typed :class:`Config`, and back."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from senmp.config.schema import (
    SYSTEMS_LISTED,
    Attr,
    AttrProblem,
    attr_error,
    listing,
    quoted,
    read_attrs,
    shown,
)
from senmp.config.searches import SEARCHES, method_attrs
from senmp.config.systems import (
    SystemProblem,
    SystemSpec,
    checked_io,
    failure,
    find_system,
    system_spec,
    system_tags,
)
from senmp.config.types import (
    CONNECTION_ATTRS,
    CONTROLLER_ATTRS,
    INTERVAL_ATTRS,
    LAYER_ATTRS,
    NETWORK_ATTRS,
    SENMP_ATTRS,
    Config,
    Connection,
    Interval,
    Layer,
    NetworkConfig,
    SenmpConfig,
)
from senmp.config.xmltree import Node, parse_xml
from senmp.errors import ConfigError, SenmpError
from senmp.registry import PluginError


def load_config(path: str | Path) -> Config:
    """The typed configuration of an experiment file; :class:`ConfigError` if it cannot run."""
    return parse_config(parse_xml(path), str(path))


def loads_config(text: str | bytes, source: str = "<string>") -> Config:
    """Like :func:`load_config`, from the text of a file."""
    raw = text.encode() if isinstance(text, str) else text
    return parse_config(parse_xml(source, raw), source)


def _children(node: Node, path: str, allowed: tuple[str, ...]) -> list[Node]:
    if node.text.strip():
        raise ConfigError(path, node.line, "text content is not allowed", element=node.tag)
    for child in node.children:
        if child.tag not in allowed:
            names = ", ".join(f"<{a}>" for a in allowed) or "none"
            raise ConfigError(
                path, child.line, f"unknown element inside <{node.tag}>",
                element=shown(child.tag), allowed=f"allowed: {names}",
            )
    return node.children


def _system_nodes(root: Node, path: str) -> list[tuple[Node, SystemSpec]]:
    """The system elements among ``root``'s children with their specs; any other element is
    a :class:`ConfigError` listing the known systems (entry points load here, by tag)."""
    found = []
    for child in root.children:
        if child.tag == "senmp":
            continue
        try:
            spec = find_system(child.tag)
        except SenmpError as exc:  # a third-party entry point that fails to load
            raise ConfigError(path, child.line, str(exc), element=shown(child.tag)) from None
        if spec is None:
            names = listing([f"<{a}>" for a in (*system_tags(), "senmp")], SYSTEMS_LISTED)
            raise ConfigError(path, child.line, "unknown element inside <controller>",
                              element=shown(child.tag), allowed=f"allowed: {names}")
        found.append((child, spec))
    return found


def parse_config(root: Node, path: str) -> Config:
    if root.tag != "controller":
        raise ConfigError(path, root.line, "the root element must be <controller>",
                          element=shown(root.tag))
    top = read_attrs(root, CONTROLLER_ATTRS, path)
    if root.text.strip():
        raise ConfigError(path, root.line, "text content is not allowed", element=root.tag)
    systems = _system_nodes(root, path)
    senmps = [k for k in root.children if k.tag == "senmp"]
    if len(systems) != 1:
        line = systems[1][0].line if len(systems) > 1 else root.line
        raise ConfigError(
            path, line, f"expected exactly one system element, found {len(systems)}",
            element="controller",
            allowed="one of " + listing([f"<{s}>" for s in system_tags()], SYSTEMS_LISTED),
        )
    if len(senmps) != 1:
        line = senmps[1].line if len(senmps) > 1 else root.line
        raise ConfigError(
            path, line, f"expected exactly one <senmp>, found {len(senmps)}", element="controller"
        )
    sys_node, spec = systems[0]
    _children(sys_node, path, ())
    values = read_attrs(sys_node, spec.attrs, path)
    try:
        system = spec.config(**values)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a third-party configuration class that refuses its values
        raise ConfigError(path, sys_node.line, f"its configuration {spec.config.__name__} "
                          f"refuses these attributes ({failure(exc)})", element=spec.tag) from None
    senmp = _parse_senmp(senmps[0], path)
    config = Config(epochs=top["epochs"], system=system, senmp=senmp, source=path)
    _check_system(config, spec, sys_node, senmps[0], path)
    _check_memory(config, senmps[0], path)
    return config


MEMORY_LIMIT = 4 * 2**30
"""Bytes the arrays of one generation may need: ensemble, weight matrices and node logs."""


def array_bytes(config: Config) -> dict[str, int]:
    """Bytes of the float64 arrays one generation of ``config`` holds, by name: the ensemble
    ``(N, n, 6)``, the weight matrices ``2 × (N, n, n)`` and the node logs ``(N, time, n)``."""
    net = config.network
    n = sum(la.size for la in net.layers) + net.biasnodes
    size = config.senmp.configs
    out = {"ensemble": size * n * 6 * 8, "weight matrices": 2 * size * n * n * 8}
    spec = system_spec(config.system.tag)
    if spec.log_steps is not None:
        logs = config.senmp.enablenodeoutputlog + config.senmp.enablenodeactionpotentiallog
        out["node logs"] = logs * size * spec.log_steps(config.system) * n * 8
    return out


def _check_memory(config: Config, senmp_node: Node, path: str) -> None:
    """Refuse sizes whose arrays could not be allocated: at validation, not during the run."""
    parts = array_bytes(config)
    total = sum(parts.values())
    if total <= MEMORY_LIMIT:
        return
    n = sum(la.size for la in config.network.layers) + config.network.biasnodes
    detail = ", ".join(f"{k} {v / 2**30:.3g} GiB" for k, v in parts.items() if v)
    raise attr_error(
        senmp_node, path, "configs", f"{config.senmp.configs} networks of {n} neurons would "
        f"need {total / 2**30:.3g} GiB ({detail})",
        f"allowed: at most {MEMORY_LIMIT // 2**30} GiB of float64 arrays per generation",
    )


def senmp_attrs(method: str) -> tuple[Attr, ...]:
    """Every attribute of ``<senmp>`` for ``method``: the core ones, with the registered methods
    as the choices of ``method``, then the method's own (its ``Settings``)."""
    core = tuple(replace(a, choices=SEARCHES.names()) if a.name == "method" else a
                 for a in SENMP_ATTRS)
    return core + method_attrs(method)


def _method_of(node: Node, path: str) -> tuple[str, tuple[Attr, ...]]:
    """The ``method`` of a ``<senmp>`` element (choices read from the registry now) and its
    attribute table; a method whose plugin cannot load is an error on the ``method`` line."""
    (method_attr,) = (a for a in SENMP_ATTRS if a.name == "method")
    method_attr = replace(method_attr, choices=SEARCHES.names())
    method = read_attrs(_only(node, ("method",)), (method_attr,), path)["method"]
    try:
        return method, senmp_attrs(method)
    except PluginError as exc:
        raise attr_error(node, path, "method", str(exc)) from None


def _only(node: Node, names: tuple[str, ...]) -> Node:
    """``node`` with only the attributes ``names`` (to read some of them first)."""
    return replace(node, attrs={k: v for k, v in node.attrs.items() if k in names})


def _foreign(node: Node, path: str, method: str, table: tuple[Attr, ...]) -> tuple[Attr, ...]:
    """The attributes of ``node`` that another built-in or registered method declares.

    Earlier versions wrote every method's attributes into each ``config.xml``: one at its
    default is read and dropped; another value is an error naming the methods it is for.
    An attribute no method declares is the usual unknown-attribute error.
    """
    known = {a.name for a in table}
    extra = [name for name in node.attrs if name not in known]
    if not extra:
        return ()
    owners: dict[str, tuple[Attr, list[str]]] = {}
    for other in SEARCHES.local_names():  # no entry point loaded for another method's attribute
        if other == method:
            continue
        for a in method_attrs(other):
            if a.name in extra:
                owners.setdefault(a.name, (a, []))[1].append(other)
    found = []
    for name in extra:
        if name not in owners:
            raise ConfigError(path, node.attr_lines.get(name, node.line), "unknown attribute",
                              element=shown(node.tag), attribute=shown(name),
                              allowed="known: " + ", ".join(a.name for a in table))
        found.append(owners[name][0])
    values = read_attrs(_only(node, tuple(extra)), tuple(found), path)
    for a in found:
        if values[a.py] != a.default:
            methods = " or ".join(f"'{m}'" for m in owners[a.name][1])
            raise attr_error(node, path, a.name, f"is for method={methods} (this file: "
                             f"'{method}')", "allowed: only with that method")
    return tuple(found)


def _parse_senmp(node: Node, path: str) -> SenmpConfig:
    method, table = _method_of(node, path)
    foreign = _foreign(node, path, method, table)
    values = read_attrs(node, table + foreign, path)
    nets = _children(node, path, ("neuralnetwork",))
    if len(nets) != 1:
        raise ConfigError(
            path, nets[1].line if nets else node.line,
            f"expected exactly one <neuralnetwork>, found {len(nets)}", element="senmp",
        )
    own = {a.py: values.pop(a.py) for a in table[len(SENMP_ATTRS):]}
    for a in foreign:
        values.pop(a.py)
    cls = SEARCHES.get(method)
    try:
        settings = cls.Settings(**own) if own else None  # type: ignore[attr-defined]
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a third-party settings class that refuses its values
        raise ConfigError(path, node.line, f"the settings of method={method!r} refuse these "
                          f"attributes ({failure(exc)})", element="senmp") from None
    return SenmpConfig(**values, network=_parse_network(nets[0], path), settings=settings)


def _parse_network(node: Node, path: str) -> NetworkConfig:
    head = read_attrs(node, NETWORK_ATTRS, path)
    kids = _children(node, path, ("layer", "connection", "interval"))
    layer_nodes = [k for k in kids if k.tag == "layer"]
    conn_nodes = [k for k in kids if k.tag == "connection"]
    int_nodes = [k for k in kids if k.tag == "interval"]
    for k in kids:
        _children(k, path, ())

    intervals: dict[str, Interval] = {}
    for n in int_nodes:
        v = read_attrs(n, INTERVAL_ATTRS, path)
        if v["id"] in intervals:
            raise attr_error(n, path, "id", f"interval '{v['id']}' is defined twice")
        if v["end"] < v["begin"]:
            raise attr_error(n, path, "end", f"{v['end']} is before begin {v['begin']}",
                             "allowed: end >= begin")
        intervals[v["id"]] = Interval(**v)
    for name in ("forward", "recurrent"):
        if name not in intervals:
            raise ConfigError(path, node.line, f"missing <interval id='{name}'>",
                              element="neuralnetwork")
    fwd, rec = intervals["forward"], intervals["recurrent"]
    if rec.begin <= fwd.end:
        n = next(n for n in int_nodes if n.attrs.get("id") == "recurrent")
        raise attr_error(n, path, "begin", f"recurrent interval starts at {rec.begin}, inside or "
                         f"before the forward interval", f"allowed: > {fwd.end}")

    layers: list[Layer] = []
    lnode: dict[str, Node] = {}
    for n in layer_nodes:
        v = read_attrs(n, LAYER_ATTRS, path)
        if v["id"] in lnode:
            raise attr_error(n, path, "id", f"layer {quoted(v['id'])} is defined twice")
        if v["time"] not in fwd:
            raise attr_error(n, path, "time", f"slot {v['time']} is outside the forward interval",
                             f"allowed: {fwd.begin}..{fwd.end}")
        lnode[v["id"]] = n
        layers.append(Layer(**v, line=n.line))
    if not layers:
        raise ConfigError(path, node.line, "no <layer>", element="neuralnetwork")
    for kind in ("input", "output"):
        of_kind = [la for la in layers if la.type == kind]
        if len(of_kind) != 1:
            where = lnode[of_kind[1].id] if len(of_kind) > 1 else node
            raise ConfigError(path, where.line, f"expected exactly one {kind} layer, "
                              f"found {len(of_kind)}", element=where.tag)

    slot_users: dict[int, str] = {la.time: f"layer '{la.id}'" for la in layers}
    connections: list[Connection] = []
    seen_edges: dict[tuple[str, str, str], int] = {}
    for n in conn_nodes:
        v = read_attrs(n, CONNECTION_ATTRS, path)
        for attr, names in (("from", (v["source"],)), ("to", v["targets"])):
            for name in names:
                if name not in lnode:
                    raise attr_error(n, path, attr, f"no layer with id {quoted(name)}",
                                     "allowed: " + listing([quoted(i) for i in lnode]))
        if len(v["functions"]) != len(v["times"]):
            raise attr_error(n, path, "time", f"{len(v['times'])} slot(s) for "
                             f"{len(v['functions'])} function(s)",
                             "allowed: one slot per function")
        if len(set(v["functions"])) != len(v["functions"]):
            raise attr_error(n, path, "function", "a function is listed twice")
        if len(set(v["targets"])) != len(v["targets"]):
            raise attr_error(n, path, "to", "a layer is listed twice")
        if v["source"] in v["targets"] and (v["functions"] != ("recurrent",)):
            raise attr_error(n, path, "function", "a connection from a layer to itself carries "
                             "feedback only", "allowed: 'recurrent' with to = from alone")
        if v["source"] in v["targets"] and len(v["targets"]) > 1:
            raise attr_error(n, path, "to", "a within-layer connection names only its own layer")
        for fn, slot in zip(v["functions"], v["times"], strict=True):
            interval = fwd if fn == "forward" else rec
            if slot not in interval:
                raise attr_error(n, path, "time", f"{fn} slot {slot} is outside the {fn} "
                                 f"interval", f"allowed: {interval.begin}..{interval.end}")
            user = slot_users.get(slot)
            if user is not None and user.startswith("layer"):
                raise attr_error(n, path, "time", f"slot {slot} is already used by {user}",
                                 "allowed: a slot of its own, apart from layer slots")
            slot_users.setdefault(slot, "connection")
            for target in v["targets"]:
                key = (v["source"], target, fn)
                if key in seen_edges:
                    edge = f"{shown(v['source'])} -> {shown(target)}"
                    raise attr_error(n, path, "to", f"the {fn} edges {edge} are already made "
                                     f"on line {seen_edges[key]}")
                seen_edges[key] = n.line
        connections.append(Connection(**v, line=n.line))

    order = (
        [la for la in layers if la.type == "input"]
        + [la for la in layers if la.type == "hidden"]
        + [la for la in layers if la.type == "output"]
    )
    return NetworkConfig(
        format=head["format"], biasnodes=head["biasnodes"], layers=tuple(order),
        connections=tuple(connections), forward=fwd, recurrent=rec,
    )


def _note(text: str) -> str:
    return f" ({text})" if text else ""


def _check_system(config: Config, spec: SystemSpec, sys_node: Node, senmp_node: Node,
                  path: str) -> None:
    """Network shape against what the system feeds it and reads from it (``spec.io``)."""
    net = config.network
    inp = next(la for la in net.layers if la.type == "input")
    out = next(la for la in net.layers if la.type == "output")
    tag = spec.tag
    try:
        n_in, outs, feeds, reads = checked_io(spec, config.system, net, path, sys_node.line)
    except SystemProblem as exc:
        raise attr_error(sys_node, path, exc.attribute, str(exc), exc.allowed) from None
    net_node = senmp_node.children[0]
    layer_node = {c.attrs.get("id"): c for c in net_node.children if c.tag == "layer"}
    if inp.size != n_in:
        raise attr_error(layer_node[inp.id], path, "size", f"<{tag}> feeds {n_in} sensory "
                         f"inputs{_note(feeds)}, the input layer has {inp.size}",
                         f"allowed: {n_in}")
    if out.size not in outs:
        raise attr_error(layer_node[out.id], path, "size", f"<{tag}> reads "
                         f"{' or '.join(map(str, outs))} outputs{_note(reads)}, the output layer "
                         f"has {out.size}", "allowed: " + " or ".join(map(str, outs)))
    _check_search(config, senmp_node, path)


def _check_search(config: Config, senmp_node: Node, path: str) -> None:
    """The method's own check of its settings with the rest of the file (``check_config``,
    raising :class:`AttrProblem` naming the attribute)."""
    cls: Any = SEARCHES.get(config.senmp.method)
    check = getattr(cls, "check_config", None)
    if check is None:
        return
    try:
        check(config)
    except AttrProblem as exc:
        raise attr_error(senmp_node, path, exc.attribute, str(exc), exc.allowed) from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a third-party check that fails
        raise ConfigError(path, senmp_node.line, f"the check of method="
                          f"{config.senmp.method!r} failed ({failure(exc)})",
                          element="senmp") from None


_ESCAPES = {"&": "&amp;", "<": "&lt;", ">": "&gt;", "'": "&apos;", '"': "&quot;",
            "\t": "&#9;", "\n": "&#10;", "\r": "&#13;"}
_ESCAPE_TABLE = str.maketrans(_ESCAPES)


def quote_attribute(text: str) -> str:
    """``text`` as an XML attribute value in single quotes that parses back to exactly
    ``text``: markup characters, both quotes and the whitespace that attribute normalisation
    would turn into spaces are written as references."""
    return "'" + text.translate(_ESCAPE_TABLE) + "'"


def _element(tag: str, schema: tuple[Attr, ...], obj: object, indent: str, close: bool,
             more: object = None, more_schema: tuple[Attr, ...] = ()) -> str:
    parts = []
    for a, holder in [*((a, obj) for a in schema), *((a, more) for a in more_schema)]:
        value = getattr(holder, a.py)
        if value is None:
            continue
        parts.append(f"{a.name}={quote_attribute(a.format(value))}")
    pad = "\n" + indent + " " * (len(tag) + 2)
    body = " ".join(parts) if len(parts) <= 5 else pad.join(parts)
    return f"{indent}<{tag} {body}{'/' if close else ''}>" if parts else f"{indent}<{tag}>"


def config_to_xml(config: Config) -> str:
    """The experiment file of ``config``, every attribute written out (defaults included)."""
    sysc = config.system
    sys_schema = system_spec(sysc.tag).attrs
    net = config.network
    lines = [f"<controller epochs='{config.epochs}'>",
             _element(sysc.tag, sys_schema, sysc, "  ", True),
             _element("senmp", SENMP_ATTRS, config.senmp, "  ", False, config.senmp.settings,
                      method_attrs(config.senmp.method)),
             _element("neuralnetwork", NETWORK_ATTRS, net, "    ", False)]
    for la in net.layers:
        lines.append(_element("layer", LAYER_ATTRS, la, "      ", True))
    for c in net.connections:
        lines.append(_element("connection", CONNECTION_ATTRS, c, "      ", True))
    for iv in (net.forward, net.recurrent):
        lines.append(_element("interval", INTERVAL_ATTRS, iv, "      ", True))
    lines += ["    </neuralnetwork>", "  </senmp>", "</controller>", ""]
    return "\n".join(lines)
