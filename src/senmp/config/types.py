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

DOUBLE_POLE_ATTRS = (
    Attr("time", "int", 100_000, low=1, high=10_000_000, doc="steps to balance"),
    Attr("polelength", "float", 1.0, low=0.05, high=10, doc="full length of pole 1 (m)"),
    Attr("nonmarkov", "bool", False),
    Attr("stopifoptimal", "bool", True),
    Attr("tracklimit", "float", 2.4, low=0.1, high=100, doc="half-length of the track (m)"),
    Attr("protocol", "choice", "thesis", choices=("thesis", "gruau", "literature")),
    Attr("norecurrent", "bool", False, doc="recurrent weights forced to 0 (DPNV variant, §6.2)"),
    Attr("force", "choice", "bangbang", choices=("bangbang", "continuous"),
         doc="+-10 N from the more active output (thesis), or 10 N times their difference"),
    Attr("minforce", "float", 0.0, low=0, high=10,
         doc="force='continuous': smallest force magnitude (N)"),
    Attr("forcegain", "float", 1.0, low=0.001, high=1000,
         doc="force='continuous': F = 10 N * clip(gain * drive, -1, 1)"),
    Attr("starttheta1", "float", None, low=-0.628329, high=0.628329,
         doc="gruau/literature: start angle of pole 1 (rad); default 0.07"),
    Attr("solutiontest", "choice", "generalisation", choices=("generalisation", "long"),
         doc="damping fitness: the champion's test, long run and 625 starts, or long run only"),
)
ROBOT_ATTRS = (
    Attr("host", "str", "localhost"),
    Attr("port", "int", 7020, low=1, high=65535),
    Attr("time", "int", 200, low=1, high=100_000, doc="control steps per network"),
    Attr("bumpers", "int", 2, low=0, high=4),
    Attr("maxspeed", "float", 200.0, low=0, low_open=True, high=1000,
         doc="Nomad units, 0.1 inch/s"),
    Attr("sonarrange", "float", 100.0, low=0, low_open=True, high=100),
    Attr("closehighmeasurements", "bool", False),
    Attr("enablelog", "bool", False),
    Attr("collideanddie", "bool", False),
    Attr("sonarcount", "int", 7, low=1, high=16),
    Attr("world", "str", None),
    Attr("collisionpenalty", "float", 0.2, low=0, high=1e6),
    Attr("connect", "bool", False, doc="drive the robot server at host:port, not the simulator"),
    Attr("nextworld", "str", None, doc="the world the run moves to after changeafter generations"),
    Attr("changeafter", "int", 0, low=0, high=10_000_000,
         doc="generations in world before the change to nextworld (0: no change)"),
    Attr("infrared", "int", 0, low=0, high=16,
         doc="front infrared proximity sensors (0.5 m), inputs after the sonars"),
)
FUNCTION_ATTRS = (
    Attr("inputs", "int", low=1, high=100_000, doc="sensory inputs the function feeds"),
    Attr("outputs", "int", low=1, high=100_000, doc="output neurons the function reads"),
    Attr("target", "float", None, low=0, doc="fitness at which a network counts as solved"),
    Attr("stopifoptimal", "bool", True),
    Attr("enabletau", "bool", True),
    Attr("enablefeedback", "bool", True),
)

GYMNASIUM_ATTRS = (
    Attr("env", "str", doc="Gymnasium environment id, e.g. CartPole-v1"),
    Attr("envargs", "str", None, doc="keyword arguments of gymnasium.make: key=value,..."),
    Attr("import", "str", None, field="imports",
         doc="module imported to make env (required for env='module:Id'); none by default"),
    Attr("episodes", "int", 5, low=1, high=10_000, doc="episodes per network and generation"),
    Attr("maxsteps", "int", None, low=1, high=10_000_000,
         doc="steps per episode (default: the env's limit)"),
    Attr("minreturn", "float", None, low=-1e15, high=1e15,
         doc="return of fitness 0 (default: the env's floor)"),
    Attr("threshold", "float", None, low=-1e15, high=1e15,
         doc="solving mean return (default: the env's)"),
    Attr("testepisodes", "int", 100, low=1, high=100_000,
         doc="episodes of the champion's solution test"),
    Attr("stopifoptimal", "bool", True),
)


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


@dataclass(frozen=True)
class DoublePoleSystemConfig:
    """``<doublepolesystem>`` (thesis §7.2)."""

    time: int
    polelength: float
    nonmarkov: bool
    stopifoptimal: bool
    tracklimit: float
    protocol: str
    norecurrent: bool = False
    force: str = "bangbang"
    minforce: float = 0.0
    forcegain: float = 1.0
    starttheta1: float | None = None
    solutiontest: str = "generalisation"
    enabletau = True
    enablefeedback = True
    tag = "doublepolesystem"


@dataclass(frozen=True)
class RobotServerConfig:
    """``<robotserver>``: the navigation system (thesis §7.3); embedded simulator by default."""

    host: str
    port: int
    time: int
    bumpers: int
    maxspeed: float
    sonarrange: float
    closehighmeasurements: bool
    enablelog: bool
    collideanddie: bool
    sonarcount: int
    world: str | None
    collisionpenalty: float
    connect: bool = False
    nextworld: str | None = None
    changeafter: int = 0
    infrared: int = 0
    enabletau = True
    enablefeedback = True
    stopifoptimal = False
    tag = "robotserver"


@dataclass(frozen=True)
class FunctionSystemConfig:
    """``<functionsystem>``: a Python fitness function ``f(networks) -> (N,)`` (not a thesis
    system); the file states the network's sizes, the run gives the function."""

    inputs: int
    outputs: int
    target: float | None
    stopifoptimal: bool
    enabletau: bool
    enablefeedback: bool
    tag = "functionsystem"


class SystemConfig(Protocol):
    """What every system configuration declares (see ``senmp.config.systems``)."""

    tag: ClassVar[str]
    enabletau: bool
    enablefeedback: bool
    stopifoptimal: bool


@dataclass(frozen=True)
class GymnasiumSystemConfig:
    """``<gymnasiumsystem>``: any Gymnasium environment (docs/gymnasium.md)."""

    env: str
    envargs: str | None
    imports: str | None
    episodes: int
    maxsteps: int | None
    minreturn: float | None
    threshold: float | None
    testepisodes: int
    stopifoptimal: bool
    enabletau = True
    enablefeedback = True
    tag = "gymnasiumsystem"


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

    def with_system(self, **changes: Any) -> Config:
        system: Any = self.system  # every system configuration is a frozen dataclass
        return replace(self, system=replace(system, **changes))


SYSTEM_CONFIGS = {"XorSystemConfig": "xorsystem"}
"""The configuration classes of the built-in systems, each declared in its task package
(``senmp.tasks.xor.XorSystemConfig``), by the tag of the system that owns it."""


def __getattr__(name: str) -> Any:
    """A built-in system's configuration class by its former name here
    (``senmp.config.types.XorSystemConfig``), through the registry of systems: this module
    imports no task."""
    tag = SYSTEM_CONFIGS.get(name)
    if tag is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from senmp.config.systems import SYSTEMS

    return SYSTEMS.get(tag).config
