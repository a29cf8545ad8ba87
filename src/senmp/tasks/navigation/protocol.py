"""The robot protocol (``docs/robot-protocol.md``): one JSON object per line, both ways.

Every message has a ``type``; every request gets exactly one reply line, whose ``type`` is the
request's or ``error``. A request may carry an ``id`` (any JSON value), echoed in its reply.
"""

from __future__ import annotations

import json
import math
from typing import Any

from senmp.errors import SenmpError

PROTOCOL = "senmp-robot"
VERSION = 1
MAX_LINE = 64 * 1024  # bytes, newline included
REQUESTS = ("hello", "reset", "sense", "act", "pose", "bye")

# error codes
MALFORMED = "malformed"  # not a JSON object on one line, or a line too long
UNKNOWN_TYPE = "unknown-type"
BAD_REQUEST = "bad-request"  # a field missing, of the wrong type or out of range
NO_HELLO = "no-hello"  # a request before the hello
BAD_VERSION = "version"
BUSY = "busy"  # another client has the robot
TIMEOUT = "timeout"


class ProtocolError(SenmpError):
    """A message that breaks the protocol; ``code`` is one of the error codes above."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        super().__init__(message)


def encode(message: dict[str, Any]) -> bytes:
    """One protocol line (compact JSON, no NaN or infinity)."""
    return (json.dumps(message, separators=(",", ":"), allow_nan=False) + "\n").encode()


def decode(line: bytes) -> dict[str, Any]:
    """The message of one line; :class:`ProtocolError` ``malformed`` if it is not one."""
    try:
        message = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise ProtocolError(MALFORMED, f"not a JSON line: {exc}") from None
    if not isinstance(message, dict):
        raise ProtocolError(MALFORMED, "a message must be a JSON object")
    if not isinstance(message.get("type"), str):
        raise ProtocolError(MALFORMED, "a message needs a string field 'type'")
    return message


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed")


def error(code: str, message: str, request: dict[str, Any] | None = None) -> dict[str, Any]:
    """An error reply."""
    out: dict[str, Any] = {"type": "error", "code": code, "message": message}
    if request is not None and "id" in request:
        out["id"] = request["id"]
    return out


def number(message: dict[str, Any], key: str, default: float | None = None) -> float:
    """A finite number field; :class:`ProtocolError` ``bad-request`` otherwise."""
    if key not in message:
        if default is None:
            raise ProtocolError(BAD_REQUEST, f"'{message['type']}' needs a number '{key}'")
        return default
    value = message[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be a finite number, got {value!r}")
    return float(value)


def integer(message: dict[str, Any], key: str, default: int, low: int, high: int) -> int:
    value = message.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be an integer in {low}..{high}, "
                                         f"got {value!r}")
    return value


def pose_field(message: dict[str, Any], key: str = "pose") -> tuple[float, float, float] | None:
    """An optional ``[x, y, heading]`` field (metres, radians)."""
    if key not in message:
        return None
    value = message[key]
    if (not isinstance(value, list) or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                   for v in value)):
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be [x, y, heading] (metres, radians), "
                                         f"got {value!r}")
    return float(value[0]), float(value[1]), float(value[2])
