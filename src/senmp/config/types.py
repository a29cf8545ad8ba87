"""The typed configuration of an experiment, one dataclass per XML element.

Field names follow the XML attribute names of the thesis files (Appendix A) so that a file and
its configuration read alike; a few properties give the thesis's words for them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, ClassVar, Protocol

from senmp.config.schema import Attr
from senmp.config.searches import settings_class

NODE_FUNCTIONS = ("linear", "threshold", "tanh", "logistic", "pulsed")
LAYER_TYPES = ("input", "hidden", "output")
EDGE_FUNCTIONS = ("forward", "recurrent")

CONTROLLER_ATTRS = (Attr("epochs", "int", low=1, high=10_000_000,
                         doc="maximum number of generations"),)

LAYER_ATTRS = (
    Attr("id", "str"),
    Attr("size", "int", low=1, high=100_000),
    Attr("type", "choice", "hidden", choices=LAYER_TYPES),
    Attr("function", "choice", choices=NODE_FUNCTIONS),
    Attr("time", "int", low=0),
)
CONNECTION_ATTRS = (
    Attr("from", "str", field="source"),
    Attr("to", "strlist", field="targets"),
    Attr("function", "choicelist", choices=EDGE_FUNCTIONS, field="functions"),
    Attr("time", "intlist", low=0, field="times"),
)
INTERVAL_ATTRS = (
    Attr("id", "choice", choices=EDGE_FUNCTIONS),
    Attr("begin", "int", low=0),
    Attr("end", "int", low=0),
)
NETWORK_ATTRS = (
    Attr("format", "int", 1, low=1, high=1),
    Attr("biasnodes", "int", 0, low=0, high=100_000),
)
SENMP_ATTRS = (
    Attr("configs", "int", low=2, high=10_000_000, doc="ensemble (population) size N"),
    Attr("offsetradius", "float", 0.0, low=0, high=1000),
    Attr("offsetsigma", "float", 0.05, low=0, low_open=True, high=1000, doc="initial 2*sigma^2"),
    Attr("normalizephase", "bool", True),
    Attr("normalizefeedback", "bool", False),
    Attr("normalizetau", "bool", False),
    Attr("resetactionpotential", "bool", True),
    Attr("locksigma", "bool", False),
    Attr("enablenodeoutputlog", "bool", False),
    Attr("enablenodeactionpotentiallog", "bool", False),
    Attr("lambda", "float", 0.01, low=1e-12, high=1, field="lambda_"),
    Attr("method", "choice", "factoredsampling"),
    Attr("seed", "int", None, low=0),
    Attr("normalizationradius", "float", None, low=0, high=1000),
)
"""The core attributes of ``<senmp>``; each search method adds its own (its ``Settings``,
``senmp.config.searches``), and the ``method`` choices are the registered methods, read when a
file is loaded."""


@dataclass(frozen=True)
class Layer:
    id: str
    size: int
    type: str
    function: str
    time: int
    line: int = field(default=0, compare=False, repr=False)


@dataclass(frozen=True)
class Connection:
    source: str
    targets: tuple[str, ...]
    functions: tuple[str, ...]
    times: tuple[int, ...]
    line: int = field(default=0, compare=False, repr=False)


@dataclass(frozen=True)
class Interval:
    id: str
    begin: int
    end: int

    def __contains__(self, slot: object) -> bool:
        return isinstance(slot, int) and self.begin <= slot <= self.end


@dataclass(frozen=True)
class NetworkConfig:
    """``<neuralnetwork>``: layers, connections and the two slot intervals."""

    format: int
    biasnodes: int
    layers: tuple[Layer, ...]
    connections: tuple[Connection, ...]
    forward: Interval
    recurrent: Interval


@dataclass(frozen=True)
class SenmpConfig:
    """``<senmp>``: the ensemble, its initialisation and the mutation switches (thesis §6.2.1),
    and in ``settings`` the attributes its search method adds (the method's ``Settings``, e.g.
    SENMP's levers or CMA-ES's ``cmasigma``), which also read as attributes of this object."""

    configs: int
    offsetradius: float
    offsetsigma: float
    normalizephase: bool
    normalizefeedback: bool
    normalizetau: bool
    resetactionpotential: bool
    locksigma: bool
    enablenodeoutputlog: bool
    enablenodeactionpotentiallog: bool
    lambda_: float
    method: str
    seed: int | None
    normalizationradius: float | None
    network: NetworkConfig
    settings: Any = None

    def __post_init__(self) -> None:
        if self.settings is None:  # the method's defaults
            object.__setattr__(self, "settings", settings_class(self.method)())

    def __getattr__(self, name: str) -> Any:
        """An attribute of the method's settings (``config.senmp.cmasigma``)."""
        if name.startswith("__") or name == "settings":
            raise AttributeError(name)
        try:
            return getattr(self.settings, name)
        except AttributeError:
            raise AttributeError(f"<senmp method={self.method!r}> has no attribute "
                                 f"{name!r}") from None

    @property
    def population_size(self) -> int:
        return self.configs

    def changed(self, **changes: Any) -> SenmpConfig:
        """This ``<senmp>`` with core attributes and the method's settings changed by field
        name; a new ``method`` starts from its own defaults unless it has the same settings."""
        method = changes.get("method", self.method)
        cls: Any = settings_class(method)
        settings: Any = changes.pop("settings", self.settings)
        names = {f.name for f in fields(cls)}
        own = {k: changes.pop(k) for k in list(changes) if k in names}
        if type(settings) is not cls:
            settings = cls(**own)
        elif own:
            settings = replace(settings, **own)
        return replace(self, settings=settings, **changes)

    def settings_dict(self) -> dict[str, Any]:
        """The method's settings by field name."""
        return asdict(self.settings)


class SystemConfig(Protocol):
    """What every system configuration declares (see ``senmp.config.systems``)."""

    tag: ClassVar[str]
    enabletau: bool
    enablefeedback: bool
    stopifoptimal: bool


@dataclass(frozen=True)
class Config:
    """A whole experiment file: ``<controller epochs>`` with one system and one ``<senmp>``."""

    epochs: int
    system: SystemConfig
    senmp: SenmpConfig
    source: str | None = field(default=None, compare=False)

    @property
    def network(self) -> NetworkConfig:
        return self.senmp.network

    def with_seed(self, seed: int | None) -> Config:
        return replace(self, senmp=replace(self.senmp, seed=seed))

    def with_epochs(self, epochs: int) -> Config:
        return replace(self, epochs=epochs)

    def with_senmp(self, **changes: Any) -> Config:
        return replace(self, senmp=self.senmp.changed(**changes))

    def to_xml(self) -> str:
        """This configuration as an experiment file (thesis Appendix A format) that
        ``senmp.loads_config`` reads back to an equal configuration."""
        from senmp.config.loader import config_to_xml

        return config_to_xml(self)

    def with_system(self, **changes: Any) -> Config:
        system: Any = self.system  # every system configuration is a frozen dataclass
        return replace(self, system=replace(system, **changes))


SYSTEM_CONFIGS = {"XorSystemConfig": "xorsystem", "DoublePoleSystemConfig": "doublepolesystem",
                  "RobotServerConfig": "robotserver", "GymnasiumSystemConfig": "gymnasiumsystem",
                  "FunctionSystemConfig": "functionsystem"}
"""The configuration classes of the built-in systems, each declared in its task package
(``senmp.tasks.xor.XorSystemConfig``, ``senmp.tasks.navigation.spec.RobotServerConfig``, …),
by the tag of the system that owns it."""


def __getattr__(name: str) -> Any:
    """A built-in system's configuration class by its former name here
    (``senmp.config.types.XorSystemConfig``), through the registry of systems: this module
    imports no task."""
    tag = SYSTEM_CONFIGS.get(name)
    if tag is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from senmp.config.systems import SYSTEMS

    return SYSTEMS.get(tag).config
