"""Experiment configuration: the thesis XML format (Appendix A) to typed dataclasses and back."""

from typing import Any

from senmp.config import types as _types
from senmp.config.loader import config_to_xml, load_config, loads_config
from senmp.config.types import (
    Config,
    Connection,
    Interval,
    Layer,
    NetworkConfig,
    SenmpConfig,
    SystemConfig,
)

__all__ = [
    "Config", "Connection", "DoublePoleSystemConfig", "FunctionSystemConfig", "Interval",
    "Layer", "NetworkConfig", "RobotServerConfig", "SenmpConfig", "SystemConfig",
    "XorSystemConfig", "config_to_xml", "load_config", "loads_config",
]


def __getattr__(name: str) -> Any:
    """A built-in system's configuration class (``senmp.config.XorSystemConfig``), declared in
    its task package and found through the registry of systems (``senmp.config.types``)."""
    if name in _types.SYSTEM_CONFIGS:
        return getattr(_types, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
