"""``senmp._atomic``: the one way output files are written — whole or not at all."""

from __future__ import annotations

import errno
import os
import stat

import pytest

from senmp._atomic import atomic_path, atomic_write_bytes, atomic_write_text
from senmp.errors import RunError


def _leftovers(d):
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("stop", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_exception_in_the_middle_of_a_write_keeps_the_old_file(tmp_path, stop) -> None:
    path = tmp_path / "fig.png"
    path.write_bytes(b"old good file")
    with pytest.raises(type(stop)), atomic_path(path) as tmp:
        tmp.write_bytes(b"half of a new")
        raise stop
    assert path.read_bytes() == b"old good file" and _leftovers(tmp_path) == []


def test_a_failed_write_is_one_line_naming_the_target(tmp_path) -> None:
    path = tmp_path / "table.md"
    path.write_text("old\n")
    with pytest.raises(RunError) as exc, atomic_path(path) as tmp:
        tmp.write_text("new")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert str(exc.value) == f"{path}: cannot write (No space left on device)"
    assert path.read_text() == "old\n" and _leftovers(tmp_path) == []
    with pytest.raises(RunError, match=r"missing/x.json: cannot write \(No such file"):
        atomic_write_text(tmp_path / "missing" / "x.json", "{}")


def test_the_temporary_file_is_hidden_beside_the_target_with_its_suffix(tmp_path) -> None:
    seen = []
    with atomic_path(tmp_path / "migration.gif") as tmp:
        seen.append((tmp.parent, tmp.name, tmp.exists()))
        tmp.write_bytes(b"GIF89a")
    (parent, name, existed), = seen
    assert parent == tmp_path and existed
    assert name.startswith(".migration.gif.") and name.endswith(".tmp.gif")
    assert (tmp_path / "migration.gif").read_bytes() == b"GIF89a"
    assert _leftovers(tmp_path) == []


def test_a_replaced_file_keeps_its_permissions(tmp_path) -> None:
    target = tmp_path / "report.html"
    target.write_text("old")
    target.chmod(0o640)
    atomic_write_text(target, "new page")
    assert target.read_text() == "new page" and stat.S_IMODE(target.stat().st_mode) == 0o640
    old = os.umask(0o022)
    try:
        atomic_write_bytes(tmp_path / "new.csv", b"a,b\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.csv").stat().st_mode) == 0o644


def test_a_symlink_at_the_target_is_replaced_not_written_through(tmp_path) -> None:
    """An output path in a directory someone else made (``DIR/report.html`` -> a file of
    yours) must not lead the write out of that directory."""
    victim = tmp_path / "elsewhere" / ".bashrc"
    victim.parent.mkdir()
    victim.write_text("mine\n")
    link = tmp_path / "d" / "report.html"
    link.parent.mkdir()
    link.symlink_to(victim)
    atomic_write_text(link, "<html>")
    assert victim.read_text() == "mine\n"
    assert not link.is_symlink() and link.read_text() == "<html>"
