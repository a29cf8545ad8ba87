"""bench/real_world.py, the 80 m experiment of docs/navigation.md, on tiny settings."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("real_world", ROOT / "bench" / "real_world.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_evolves_drives_and_drives_again_the_same(tmp_path, capsys):
    script = _script()
    args = ["--seeds", "2", "--first-seed", "3", "--turns", "2", "--rooms", "2", "--seconds",
            "5", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "r.json")]
    report = script.main(args)
    rows = report["rows"]
    assert [r["seed"] for r in rows] == [3, 4]
    for row in rows:
        assert row["real"]["world"] == "corridor-80m" and row["real"]["seconds"] == 5.0
        assert row["evolve_seconds"] > 0
    assert json.loads((tmp_path / "r.json").read_text())["rows"][0]["seed"] == 3
    printed = capsys.readouterr().out
    assert "| 3 |" in printed and "| mean |" in printed
    again = script.main([*args, "--reuse"])["rows"]
    assert [r["real"] for r in again] == [r["real"] for r in rows]
    assert all(r["evolve_seconds"] is None for r in again)  # not evolved again
