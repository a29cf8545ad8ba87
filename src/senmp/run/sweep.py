"""Many seeded runs of one configuration, in parallel, with their statistics.

``senmp sweep FILE --seeds 1-100`` runs every seed in its own process (each run evaluates
serially), writes one CSV row and one JSON summary per run, and prints the mean, sd and median
of the generation and evaluations of first solution and of every milestone.
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing
import sys
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from senmp.config import Config, config_to_xml, loads_config
from senmp.errors import SenmpError


def parse_seeds(text: str) -> list[int]:
    """``"1-100"``, ``"1,5,9"`` or ``"1-10,20"`` as a list of seeds."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a:
                    raise ValueError
                seeds.extend(range(a, b + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise SenmpError(f"seeds '{text}': expected e.g. 1-100 or 1,5,9") from None
    if any(s < 0 for s in seeds):
        raise SenmpError(f"seeds '{text}': seeds are non-negative")
    return seeds


def variants(config: Config, spec: str) -> list[tuple[str, Config]]:
    """``"ATTR=V1,V2,..."`` as one configuration per value, for an attribute of ``<senmp>`` or of
    the system element (XML names, values checked as in a file)."""
    from senmp.config.systems import system_spec
    from senmp.config.types import SENMP_ATTRS

    name, sep, values = spec.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise SenmpError(f"--vary '{spec}': expected ATTR=V1,V2,... (e.g. configs=12,24,48)")
    system_attrs = system_spec(config.system.tag).attrs
    where = {a.name: ("senmp", a) for a in SENMP_ATTRS if a.name != "seed"}
    where.update({a.name: ("system", a) for a in system_attrs})
    if name not in where:
        known = ", ".join(sorted(where))
        raise SenmpError(f"--vary: '{name}' is not an attribute of <senmp> or "
                         f"<{config.system.tag}> (known: {known})")
    element, attr = where[name]
    out = []
    for text in values.split(","):
        try:
            value = attr.parse(text)
        except ValueError as exc:
            raise SenmpError(f"--vary {name}: {exc} ({attr.allowed()})") from None
        changed = (config.with_senmp(**{attr.py: value}) if element == "senmp"
                   else config.with_system(**{attr.py: value}))
        out.append((f"{name}={text.strip()}", changed))
    return out


def _one(xml: str, seed: int, out: str | None, epochs: int | None) -> dict[str, Any]:
    from senmp.run.loop import Run

    config = loads_config(xml, "<sweep config>")
    return Run(config, seed=seed, out=out, workers=1).run(epochs)


def describe(values: Iterable[float | None]) -> dict[str, float | int | None]:
    """Count, mean, sd (n−1), median, min and max of the values that are not ``None``."""
    vals = np.array([v for v in values if v is not None], dtype=float)
    if vals.size == 0:
        return {"n": 0, "mean": None, "sd": None, "median": None, "min": None, "max": None}
    return {
        "n": int(vals.size), "mean": float(vals.mean()),
        "sd": float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
        "median": float(np.median(vals)), "min": float(vals.min()), "max": float(vals.max()),
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Statistics over the summaries of a sweep's runs."""
    solved = [r for r in rows if r["solved"]]
    stats: dict[str, Any] = {
        "runs": len(rows),
        "solved": len(solved),
        "success_rate": len(solved) / len(rows) if rows else math.nan,
        "solved_generation": describe(r["solved_generation"] for r in rows),
        "solved_evaluations": describe(r["solved_evaluations"] for r in rows),
        "wall_seconds": describe(r["wall_seconds"] for r in rows),
    }
    names = sorted({k for r in rows for k in (r.get("milestones") or {})})
    for name in names:
        stats[f"first_{name}"] = describe((r.get("milestones") or {}).get(name) for r in rows)
    return stats


def sweep(config: Config, seeds: list[int], out: str | Path | None = None, *,
          workers: int = 1, epochs: int | None = None,
          progress: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run ``config`` once per seed; with ``out``, each run in ``out/seed-S`` and the table in
    ``out/runs.csv`` and ``out/sweep.json``. Returns the statistics and the per-run rows."""
    xml = config_to_xml(config)
    base = Path(out) if out is not None else None
    if base is not None:
        base.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx) as pool:
        futures = {
            pool.submit(_one, xml, s, str(base / f"seed-{s}") if base else None, epochs): s
            for s in seeds
        }
        for fut in as_completed(futures):
            row = fut.result()
            rows.append(row)
            if progress is not None:
                progress(row)
    rows.sort(key=lambda r: r["seed"])
    result = {"statistics": summarise(rows), "runs": rows}
    if base is not None:
        _write_table(base / "runs.csv", rows)
        (base / "sweep.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    milestones = sorted({k for r in rows for k in (r.get("milestones") or {})})
    cols = ["seed", "solved", "solved_generation", "solved_evaluations", "generations",
            "evaluations", "best_fitness", "wall_seconds"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols + [f"first_{m}" for m in milestones])
        for r in rows:
            w.writerow([r[c] for c in cols] + [(r.get("milestones") or {}).get(m)
                                               for m in milestones])
