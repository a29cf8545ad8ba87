"""Experiment configuration: the thesis XML format (Appendix A) to typed dataclasses and back."""

from senmp.config.loader import config_to_xml, load_config, loads_config
from senmp.config.types import (
    Config,
    Connection,
    DoublePoleSystemConfig,
    FunctionSystemConfig,
    Interval,
    Layer,
    NetworkConfig,
    RobotServerConfig,
    SenmpConfig,
    SystemConfig,
    XorSystemConfig,
)

__all__ = [
    "Config", "Connection", "DoublePoleSystemConfig", "FunctionSystemConfig", "Interval",
    "Layer", "NetworkConfig", "RobotServerConfig", "SenmpConfig", "SystemConfig",
    "XorSystemConfig", "config_to_xml", "load_config", "loads_config",
]
