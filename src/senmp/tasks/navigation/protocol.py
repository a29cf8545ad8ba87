"""The robot protocol (``docs/robot-protocol.md``): one JSON object per line, both ways.

Every message has a ``type``; every request gets exactly one reply line, whose ``type`` is the
request's or ``error``. A request may carry an ``id`` (any JSON value), echoed in its reply.
Version 2 added the ``challenge`` handshake: a server with a shared token serves only a client
whose ``hello`` carries ``proof``, the HMAC of the token and the challenge's nonce.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
from pathlib import Path
from typing import Any

from senmp.errors import SenmpError

PROTOCOL = "senmp-robot"
VERSION = 2
MAX_LINE = 64 * 1024  # bytes, newline included
MAX_DEPTH = 32  # nested arrays and objects in one message
MAX_DIGITS = 15  # digits of an integer: every one is exact as a double
MAX_COORDINATE = 1e6  # metres: the largest |x| or |y| of a pose the client accepts
REQUESTS = ("challenge", "hello", "reset", "sense", "act", "pose", "bye")
TOKEN_ENV = "SENMP_ROBOT_TOKEN"
TOKEN_MIN, TOKEN_MAX = 16, 1024  # characters of a shared token
NONCE_BYTES = 32  # random bytes of a challenge (64 hex digits)

# error codes
MALFORMED = "malformed"  # not a JSON object on one line, or a line too long
UNKNOWN_TYPE = "unknown-type"
BAD_REQUEST = "bad-request"  # a field missing, of the wrong type or out of range
NO_HELLO = "no-hello"  # a request before the hello
BAD_VERSION = "version"
BUSY = "busy"  # another client has the robot
TIMEOUT = "timeout"
UNAUTHORIZED = "unauthorized"  # a hello without the token's proof, or a request before it


class ProtocolError(SenmpError):
    """A message that breaks the protocol; ``code`` is one of the error codes above."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        super().__init__(message)


def encode(message: dict[str, Any]) -> bytes:
    """One protocol line (compact JSON, no NaN or infinity)."""
    return (json.dumps(message, separators=(",", ":"), allow_nan=False) + "\n").encode()


def decode(line: bytes) -> dict[str, Any]:
    """The message of one line; :class:`ProtocolError` ``malformed`` if it is not JSON,
    ``bad-request`` if it nests deeper than ``MAX_DEPTH`` or holds a number out of range."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(MALFORMED, f"not a JSON line: {exc}") from None
    _check_depth(text)
    try:
        message = json.loads(text, parse_int=_integer, parse_float=_float,
                             parse_constant=_no_constant)
    except ProtocolError:
        raise
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        raise ProtocolError(MALFORMED, f"not a JSON line: {exc}") from None
    if not isinstance(message, dict):
        raise ProtocolError(MALFORMED, "a message must be a JSON object")
    if not isinstance(message.get("type"), str):
        raise ProtocolError(MALFORMED, "a message needs a string field 'type'")
    return message


def _check_depth(text: str) -> None:
    """Refuse arrays and objects nested deeper than ``MAX_DEPTH`` before parsing them (the
    parser recurses once per level)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth, in_string, escaped = 0, False, False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise ProtocolError(BAD_REQUEST, f"arrays and objects nest deeper than "
                                                 f"{MAX_DEPTH} levels")
        elif char in "]}":
            depth -= 1


def _integer(digits: str) -> int:
    if len(digits.lstrip("-")) > MAX_DIGITS:
        raise ProtocolError(BAD_REQUEST, f"an integer has more than {MAX_DIGITS} digits "
                                         f"({shorten(digits)})")
    return int(digits)


def _float(literal: str) -> float:
    value = float(literal)
    if not math.isfinite(value):
        raise ProtocolError(BAD_REQUEST, f"the number {shorten(literal)} is out of the range of "
                                         "a double")
    return value


def shorten(text: str, limit: int = 24) -> str:
    """``text``, cut to ``limit`` characters for an error message."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed")


def error(code: str, message: str, request: dict[str, Any] | None = None) -> dict[str, Any]:
    """An error reply."""
    out: dict[str, Any] = {"type": "error", "code": code, "message": message}
    if request is not None and "id" in request:
        out["id"] = request["id"]
    return out


def number(message: dict[str, Any], key: str, default: float | None = None) -> float:
    """A finite number field (not a bool); :class:`ProtocolError` ``bad-request`` otherwise."""
    if key not in message:
        if default is None:
            raise ProtocolError(BAD_REQUEST, f"'{message['type']}' needs a number '{key}'")
        return default
    value = _finite(message[key])
    if value is None:
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be a finite number, "
                                         f"got {shorten(repr(message[key]))}")
    return value


def _finite(value: Any) -> float | None:
    """``value`` as a finite float, or None if it is not a finite JSON number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        out = float(value)
    except OverflowError:
        return None
    return out if math.isfinite(out) else None


def integer(message: dict[str, Any], key: str, default: int, low: int, high: int) -> int:
    """An integer field in ``low..high`` (not a bool, not a float)."""
    value = message.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be an integer in {low}..{high}, "
                                         f"got {shorten(repr(value))}")
    return value


def pose_field(message: dict[str, Any], key: str = "pose") -> tuple[float, float, float] | None:
    """An optional ``[x, y, heading]`` field (metres, radians)."""
    if key not in message:
        return None
    value = message[key]
    ok = isinstance(value, list) and len(value) == 3
    x, y, heading = (_finite(v) for v in value) if ok else (None, None, None)
    if x is None or y is None or heading is None:
        raise ProtocolError(BAD_REQUEST, f"'{key}' must be [x, y, heading] (metres, radians), "
                                         f"got {shorten(repr(value), 80)}")
    return x, y, heading


# -- the shared token ------------------------------------------------------------------------------

def check_token(token: str, where: str) -> str:
    """``token`` if it is 16 to 1024 printable ASCII characters without spaces; a one-line
    :class:`~senmp.errors.SenmpError` naming ``where`` (a file or variable) otherwise."""
    if not TOKEN_MIN <= len(token) <= TOKEN_MAX:
        raise SenmpError(f"{where}: a robot token must have {TOKEN_MIN} to {TOKEN_MAX} "
                         f"characters, this one has {len(token)}")
    if not all("!" <= char <= "~" for char in token):
        raise SenmpError(f"{where}: a robot token is printable ASCII without spaces or line "
                         "breaks (e.g. python -c 'import secrets; print(secrets.token_hex(32))')")
    return token


def read_token_file(path: str | Path) -> str:
    """The token in the file ``path`` (surrounding whitespace, such as the final newline, is
    not part of it)."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(TOKEN_MAX + 4096)
    except OSError as exc:
        raise SenmpError(f"{path}: cannot read the robot token: {exc.strerror or exc}") from None
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise SenmpError(f"{path}: a robot token is printable ASCII, this file is not "
                         "text") from None
    return check_token(text.strip(), str(path))


def token_from(path: str | Path | None) -> str | None:
    """The token of a ``--token-file`` (``path``), else of the ``SENMP_ROBOT_TOKEN``
    environment variable, else None (an empty variable counts as unset)."""
    if path is not None:
        return read_token_file(path)
    value = os.environ.get(TOKEN_ENV, "").strip()
    return check_token(value, f"environment variable {TOKEN_ENV}") if value else None


def proof(token: str, nonce: str) -> str:
    """What a client's ``hello`` sends for a challenge's ``nonce``: HMAC-SHA256 keyed with the
    token over ``senmp-robot 2 NONCE``, as 64 hex digits (the token itself never travels)."""
    message = f"{PROTOCOL} {VERSION} {nonce}".encode("ascii")
    return hmac.new(token.encode("ascii"), message, hashlib.sha256).hexdigest()


def proof_matches(token: str, nonce: str, given: object) -> bool:
    """Whether ``given`` is the proof for ``token`` and ``nonce`` (compared in constant time)."""
    if not isinstance(given, str) or not given.isascii():
        return False
    return hmac.compare_digest(proof(token, nonce), given)
