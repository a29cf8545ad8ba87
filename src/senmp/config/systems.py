"""The systems (tasks) an experiment can name, each registered once as a :class:`SystemSpec`.

A system element of the XML (``<xorsystem>``, ``<doublepolesystem>``, …) is one record: its tag,
its configuration dataclass and attribute table, the task that evaluates an ensemble on it, the
network sizes it feeds and reads, and the figures that show its behaviour. The loader, the size
check, ``senmp validate``, the run loop, the mutation switches and ``senmp plot``/``report`` all
read this record, and nothing else, about a system.

The systems are the :class:`~senmp.registry.Registry` :data:`SYSTEMS`, by tag: the built-in
ones (each spec owned by its task package and named here by a ``module:object`` string, so
that this layer imports no task), those registered in this process
(``SYSTEMS.register(tag, spec)`` or :func:`register_system`) and those that third-party
packages declare under the entry-point group ``senmp.tasks``: the entry point's name is the
element's tag and it names a :class:`SystemSpec` (or a callable returning one), loaded the
first time a file uses that tag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, is_dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

from senmp.config.schema import SYSTEMS_LISTED, Attr, listing
from senmp.errors import ConfigError, SenmpError
from senmp.registry import (  # noqa: F401 - MESSAGE_CHARS: its old home
    MESSAGE_CHARS,
    Registry,
    failure,
    resolve,
)

if TYPE_CHECKING:
    from senmp.config.types import Config, NetworkConfig

ENTRY_POINT_GROUP = "senmp.tasks"
"""The entry-point group third-party packages declare their systems in."""

REQUIRED_PROPERTIES = ("enabletau", "enablefeedback", "stopifoptimal")
"""What every system configuration declares (a field or a class attribute): whether the
mutation moves τ and the feedback genes (thesis §6.2.1) and whether a solution ends the run."""

Ref = str | Callable[..., Any]
"""A callable, or the ``module:object`` string naming one (imported when first used)."""


class Sizes(NamedTuple):
    """What a system feeds the input layer and reads from the output layer; ``feeds`` and
    ``reads`` say from what, for the error message (e.g. ``"CartPole-v1 observation"``)."""

    inputs: int
    outputs: tuple[int, ...]
    feeds: str = ""
    reads: str = ""


class SystemProblem(ValueError):
    """A system configuration that cannot run: raised by a spec's ``io`` naming the attribute."""

    def __init__(self, attribute: str, message: str, allowed: str = "") -> None:
        super().__init__(message)
        self.attribute, self.allowed = attribute, allowed


@dataclass(frozen=True)
class TaskFigure:
    """One figure of a system's behaviour, drawn for each run: ``draw(record, generations=…)``
    returns a Matplotlib figure or ``None`` (nothing to draw for this run)."""

    stem: str
    caption: str
    draw: Ref
    takes_generations: bool = False

    def function(self) -> Callable[..., Any]:
        return resolve(self.draw, f"figure {self.stem!r}")


@dataclass(frozen=True)
class SystemSpec:
    """Everything senmp knows about one system element.

    - ``tag``: the XML element, also ``config.tag`` of its configuration class;
    - ``config``: a frozen dataclass built from the attributes, declaring
      :data:`REQUIRED_PROPERTIES`; ``attrs``: one :class:`Attr` per XML attribute, read from
      the dataclass when its fields are declared with
      :func:`~senmp.config.schema.attribute` (``attrs_of(config)``: declared once);
    - ``task``: ``(config, spec) -> Task``, usually the :class:`~senmp.tasks.base.Task` class;
    - ``io``: ``(system config, network config) -> Sizes`` (or ``(n_inputs, allowed output
      sizes)``): what the system feeds the input layer and reads from the output layer
      (may raise :class:`SystemProblem`);
    - ``figures``: behaviour figures for ``senmp plot``/``report`` (the built-in systems'
      are registered by ``senmp.viz`` for their tags instead: this layer names no viz);
    - ``name``, ``fitness_label``, ``fitness_log``, ``generations`` (the generations the thesis
      draws), ``show_sigma``, ``fitness_figure`` (``(series, runs) -> Figure`` replacing the
      default curve), ``log_steps`` (steps per network of the node logs): how figures read;
    - ``unchecked``: ``(system config) -> str | None``, what validation left for the run to
      check and why (e.g. a module the run would import), which ``senmp validate`` prints;
    - ``controller``: ``(config, spec, history) -> senmp.policy.ControllerIO``, the system's
      observation and action mapping for an exported controller (``senmp export``,
      docs/policy.md); ``history(key)`` is a recorded extra over the generations before the
      exported one (or None). None: the system's controllers cannot be exported.
    """

    tag: str
    config: type
    attrs: tuple[Attr, ...]
    task: Ref
    io: Callable[[Any, NetworkConfig], tuple[Any, ...]]
    figures: tuple[TaskFigure, ...] = ()
    name: str = ""
    fitness_label: str = "fitness"
    fitness_log: bool = False
    generations: tuple[int, ...] = ()
    show_sigma: bool = True
    fitness_figure: Ref | None = None
    log_steps: Callable[[Any], int] | None = None
    unchecked: Callable[[Any], str | None] | None = None
    controller: Ref | None = None

    def __post_init__(self) -> None:
        problem = spec_problem(self)
        if problem:
            raise SenmpError(f"system <{self.tag}>: {problem}")

    def make_task(self, config: Config, spec: Any) -> Any:
        """The task of this system for ``config`` and its network ``spec`` (a
        ``senmp.model.network.NetworkSpec``; the task is a ``senmp.tasks.base.Task``: this
        layer knows neither)."""
        factory = resolve(self.task, f"the task of <{self.tag}>")
        return factory(config, spec)

    def controller_io(self, config: Config, spec: Any, history: Callable[[str], Any]) -> Any:
        """The observation and action mapping of this system's controller (``controller``),
        or a :class:`SenmpError` saying in one line that it cannot be exported."""
        if self.controller is None:
            raise SenmpError(f"<{self.tag}>: this system's controllers cannot be exported "
                             "(its system spec declares no controller mapping)")
        describe = resolve(self.controller, f"the controller mapping of <{self.tag}>")
        return describe(config, spec, history)

    @property
    def title(self) -> str:
        return self.name or self.tag


def spec_problem(spec: SystemSpec) -> str | None:
    """What makes ``spec`` unusable, or ``None``: checked once, when it is registered."""
    if not spec.tag.isidentifier():
        return "the tag must be an XML name of letters, digits and '_'"
    if not (isinstance(spec.config, type) and is_dataclass(spec.config)):
        return "config must be a dataclass"
    if getattr(spec.config, "tag", None) != spec.tag:
        return f"its config class {spec.config.__name__} must declare tag = {spec.tag!r}"
    names = {f.name for f in fields(spec.config)}
    for prop in REQUIRED_PROPERTIES:
        if prop not in names and not hasattr(spec.config, prop):
            return f"its config class {spec.config.__name__} declares no {prop!r}"
    attrs = {a.py for a in spec.attrs}
    if names - attrs:
        return f"config fields without an attribute: {', '.join(sorted(names - attrs))}"
    if attrs - names:
        return f"attributes without a config field: {', '.join(sorted(attrs - names))}"
    return None


def _system_spec(name: str, obj: Any) -> SystemSpec:
    """``obj``, or what calling it returns, if that is the :class:`SystemSpec` of ``<name>``
    (else ``TypeError``/``ValueError`` saying what it is instead)."""
    spec = obj
    if not isinstance(obj, SystemSpec) and callable(obj):
        try:
            spec = obj()
        except (SenmpError, KeyboardInterrupt):
            raise
        except BaseException as exc:  # a factory of the plugin's that fails (or exits)
            raise TypeError(f"failed to load ({failure(exc)})") from None
    if not isinstance(spec, SystemSpec):
        raise TypeError(f"gives {type(spec).__name__}, not a senmp SystemSpec")
    if spec.tag != name:
        raise ValueError(f"registers <{spec.tag}>, not <{name}>")
    return spec


SYSTEMS: Registry[SystemSpec] = Registry(
    "system", ENTRY_POINT_GROUP, {
        "xorsystem": "senmp.tasks.xor:SYSTEM",
        "doublepolesystem": "senmp.tasks.double_pole.spec:SYSTEM",
        "robotserver": "senmp.tasks.navigation.spec:SYSTEM",
        "gymnasiumsystem": "senmp.tasks.gymnasium.spec:SYSTEM",
        "functionsystem": "senmp.tasks.function:SYSTEM",
    }, check=_system_spec, reserved=("senmp",))
"""The system elements by tag: the built-in ones, those registered in this process
(``SYSTEMS.register(tag, spec)``, or :func:`register_system`) and those declared under the
entry-point group ``senmp.tasks`` (a :class:`SystemSpec`, or a callable returning one)."""


def register_system(spec: SystemSpec) -> SystemSpec:
    """Make ``spec`` known in this process (what an entry point does for every process)."""
    if not isinstance(spec, SystemSpec):
        raise SenmpError(f"register_system() takes a senmp SystemSpec, not "
                         f"{type(spec).__name__}")
    if SYSTEMS.is_builtin(spec.tag) or spec.tag == "senmp":
        raise SenmpError(f"<{spec.tag}> is a built-in element of senmp and cannot be replaced")
    SYSTEMS.register(spec.tag, spec)
    return spec


def system_tags() -> tuple[str, ...]:
    """Every known system tag: built-in, registered, and declared by an entry point."""
    return SYSTEMS.names()


def find_system(tag: str) -> SystemSpec | None:
    """The spec of ``tag``, loading its entry point the first time; ``None`` if unknown (a
    broken plugin is one :class:`~senmp.registry.PluginError`)."""
    return SYSTEMS.find(tag)


def system_spec(tag: str) -> SystemSpec:
    """The spec of a known ``tag`` (:class:`SenmpError` listing the known ones otherwise)."""
    spec = find_system(tag)
    if spec is None:
        known = listing([f"<{t}>" for t in system_tags()], SYSTEMS_LISTED)
        raise SenmpError(f"no system <{tag}> is registered (known: {known})")
    return spec


def spec_of(config: Config) -> SystemSpec:
    """The spec of ``config``'s system element."""
    return system_spec(config.system.tag)


def checked_io(spec: SystemSpec, system: Any, network: NetworkConfig, path: str,
               line: int | None) -> Sizes:
    """``spec.io(system, network)`` as :class:`Sizes`; a failure of a third-party ``io`` is a
    :class:`ConfigError` (a :class:`SystemProblem` passes through)."""
    try:
        inputs, outputs, *notes = spec.io(system, network)
        return Sizes(int(inputs), tuple(int(o) for o in outputs), *notes)
    except (SystemProblem, KeyboardInterrupt):
        raise
    except BaseException as exc:
        raise ConfigError(path, line, f"the input/output sizes of <{spec.tag}> cannot be "
                          f"computed ({failure(exc)})", element=spec.tag) from None
