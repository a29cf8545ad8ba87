"""Paths read from records (a manifest, a table) are data someone may have written: each must
name something inside the directory it belongs to, symbolic links resolved."""

from __future__ import annotations

from pathlib import Path, PurePath

from senmp.errors import RunError

__all__ = ["default_examples", "inside"]


def default_examples() -> Path:
    """``examples/thesis`` of the source tree, else of the working directory."""
    here = Path(__file__).resolve().parents[2] / "examples" / "thesis"
    return here if here.is_dir() else Path("examples") / "thesis"


def inside(base: str | Path, relative: str, what: str) -> Path:
    """``base / relative`` if it is a relative path that stays inside ``base`` once ``..`` and
    symbolic links are resolved; else a one-line :class:`RunError` saying ``what`` names it
    (e.g. ``D/analysis.json: cases[0].directory``)."""
    shown = repr(relative[:80])
    if not relative or "\0" in relative:
        raise RunError(f"{what}: {shown} is not a path")
    if PurePath(relative).is_absolute():
        raise RunError(f"{what}: {shown} is an absolute path; a path in a record must be "
                       f"relative to {base}")
    root = Path(base)
    path = root / relative
    try:
        escapes = not path.resolve().is_relative_to(root.resolve())
    except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, a name too long
        raise RunError(f"{what}: {shown} cannot be resolved ({exc})") from None
    if escapes:
        raise RunError(f"{what}: {shown} leads outside {base}")
    return path
