"""``senmp bench ablation``: one lever at a time against a preset's configuration.

Each *variant* is the preset's configuration with one or more attributes of ``<senmp>`` or of
the system changed (``--lever selection=proportional``, ``--lever configs=16/beta=2``); the
first row is the preset itself. Every variant runs the same seeds; the runs are spread over a
local process pool (one run per process, the same run as a serial one). The table gives, per
variant, solved runs, evaluations of the solved runs (mean ± sd, median), generations, the
625-start generalisation score of the solutions (mean, min) and wall time per run.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from senmp._atomic import atomic_write_text
from senmp._procs import process_pool
from senmp.arguments import at_least
from senmp.bench.double_pole import (
    FIELDS,
    Preset,
    ResultWriter,
    RunRecord,
    _fmt,
    _stats,
    add_output_arguments,
    default_examples,
    plural,
    results_line,
    runs_count,
)
from senmp.config import Config, config_to_xml, loads_config
from senmp.config.schema import comma_items
from senmp.errors import ConfigError, SenmpError


@dataclass(frozen=True)
class Variant:
    label: str
    """``preset`` or the changes, e.g. ``selection=proportional``."""
    config: Config


def parse_lever(base: Config, text: str) -> Variant:
    """``ATTR=V`` or ``ATTR=V/ATTR2=W``: the base configuration with those attributes set (the
    attribute names and values of the experiment files, checked as in a file)."""
    from senmp.run.sweep import variants

    config = base
    if not text.strip():
        raise SenmpError(f"--lever '{text}': expected ATTR=VALUE (e.g. selection=proportional)")
    parts = comma_items(text, "--lever", sep="/")
    for part in parts:
        name, sep, value = part.partition("=")
        if not sep or "," in value:
            raise SenmpError(f"--lever '{part}': expected one ATTR=VALUE (join several with /)")
        [(_, config)] = [v for v in variants(config, part)]
    try:  # every variant a valid configuration before any run
        loads_config(config_to_xml(config), f"--lever {text}")
    except ConfigError as exc:  # without the generated file's line
        raise SenmpError(f"--lever {text}: {exc.detail}") from None
    return Variant("/".join(parts), config)


def _one(xml: str, seed: int) -> dict[str, Any]:
    from senmp.bench.double_pole import run_senmp

    return run_senmp(loads_config(xml, "<ablation config>"), seed, workers=1)


def ablation_variants(preset: Preset, levers: Sequence[str], *, epochs: int | None = None,
                      examples: Path | None = None) -> list[Variant]:
    """The preset and each lever's variant, every one a valid configuration and each a
    different one (a lever that changes nothing, or repeats another, is refused: its runs
    would be the same runs counted twice)."""
    base = preset.config(examples or default_examples())
    if epochs is not None:
        base = base.with_epochs(epochs)
    found = [Variant("preset", base)]
    seen = {config_to_xml(base): "the preset"}
    for text in levers:
        variant = parse_lever(base, text)
        xml = config_to_xml(variant.config)
        if xml in seen:
            raise SenmpError(f"--lever {text}: the same configuration as {seen[xml]} (give "
                             f"each variant once)")
        seen[xml] = f"--lever {text}"
        found.append(variant)
    return found


def run_ablation(preset: Preset, levers: Sequence[str], *, runs: int, seed0: int,
                 workers: int, epochs: int | None = None, examples: Path | None = None,
                 report: Callable[[RunRecord], None] | None = None
                 ) -> tuple[list[Variant], list[RunRecord]]:
    """Seeds ``seed0 … seed0 + runs − 1`` of the preset and of each lever's variant, at most
    ``workers`` runs at once (and no more than the runs or the cores)."""
    from senmp.run.sweep import pool_size

    found = ablation_variants(preset, levers, epochs=epochs, examples=examples)
    jobs = [(v, s) for v in found for s in range(seed0, seed0 + runs)]
    records: list[RunRecord] = []
    with process_pool(pool_size(workers, len(jobs))) as pool:
        futures = {pool.submit(_one, config_to_xml(v.config), s): (v, s) for v, s in jobs}
        try:
            for fut in as_completed(futures):
                v, s = futures[fut]
                record = RunRecord(preset=preset.name, method=v.label, seed=s, **fut.result())
                records.append(record)
                if report is not None:
                    report(record)
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    order = {v.label: i for i, v in enumerate(found)}
    records.sort(key=lambda r: (order[r.method], r.seed))
    return found, records


def ablation_table(preset: Preset, variants: Sequence[Variant], records: Sequence[RunRecord]
                   ) -> str:
    """The Markdown table: a row per variant."""
    lines = [f"**{preset.name}** — one lever at a time ({preset.description})", "",
             "| variant | solved | evaluations mean ± sd | median | generations mean | "
             "generalisation (of 625) mean, min | wall s/run |",
             "|---|---|---|---|---|---|---|"]
    for v in variants:
        rs = [r for r in records if r.method == v.label]
        solved = [r for r in rs if r.solved]
        ev = _stats([r.evaluations for r in solved])
        gen = _stats([r.generations for r in solved])
        gz = _stats([r.generalisation for r in solved if r.generalisation is not None])
        wall = _stats([r.wall_seconds for r in rs])
        lines.append(f"| {v.label} | {len(solved)}/{len(rs)} | {_fmt(ev['mean'])} ± "
                     f"{_fmt(ev['sd'])} | {_fmt(ev['median'])} | {_fmt(gen['mean'], 1)} | "
                     f"{_fmt(gz['mean'])}, {_fmt(gz['min'])} | {_fmt(wall['mean'], 2)} |")
    return "\n".join(lines)


RESULT_FILES = ("runs.csv", "table.md", "summary.json")
"""What :func:`write_results` writes."""


def write_results(out: Path, preset: Preset, variants: Sequence[Variant],
                  records: Sequence[RunRecord], meta: dict[str, Any]) -> None:
    """``runs.csv``, ``table.md`` and ``summary.json``, each replaced whole (an old file
    survives a failed write)."""
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FIELDS)
    for r in records:
        w.writerow([getattr(r, f) for f in FIELDS])
    atomic_write_text(out / "runs.csv", buf.getvalue())
    atomic_write_text(out / "table.md", ablation_table(preset, variants, records) + "\n")
    atomic_write_text(out / "summary.json", json.dumps(
        {"meta": meta, "variants": [v.label for v in variants],
         "runs": [asdict(r) for r in records]}, indent=2) + "\n")


def cmd_ablation(args: Any) -> int:
    from senmp.bench.double_pole import PRESETS
    from senmp.run.evaluators import usable_workers

    if args.preset not in PRESETS:
        raise SenmpError(f"unknown preset {args.preset!r} (known: {', '.join(PRESETS)})")
    preset = PRESETS[args.preset]
    levers = args.lever or []
    total = args.runs * len(ablation_variants(preset, levers, epochs=args.epochs,
                                              examples=args.examples))
    workers = usable_workers(args.workers, total, f"the ablation has {total} run"
                                                   f"{'s' if total != 1 else ''}")
    out = None if args.no_save else args.out / preset.name
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    wall = time.perf_counter()
    with ResultWriter(out) as writer:  # owned and writable before any run; rows as they end

        def report(r: RunRecord) -> None:
            writer.add(r)
            if not args.quiet:
                state = "solved" if r.solved else "unsolved"
                print(f"{r.method} seed {r.seed}: {state}, "
                      f"{plural(r.evaluations, 'evaluation')}", flush=True)

        variants, records = run_ablation(preset, levers, runs=args.runs, seed0=args.seed0,
                                         workers=workers, epochs=args.epochs,
                                         examples=args.examples, report=report)
        print(ablation_table(preset, variants, records))
        elapsed = time.perf_counter() - wall
        print(f"{len(records)} runs in {elapsed:.0f} s of wall time")
        if out is not None:
            write_results(out, preset, variants, records, {
                "started": started, "wall_seconds": round(elapsed, 1), "runs": args.runs,
                "seed0": args.seed0, "workers": workers, "levers": levers})
            print(results_line(out, RESULT_FILES))
    return 0


def add_parser(sub: Any, positive: Any) -> None:
    p = sub.add_parser(
        "ablation", help="a preset against variants with one lever changed each",
        description="Seeded runs of a double pole preset and of variants of it, each with the "
                    "attributes of one --lever changed; a table of solved runs, evaluations, "
                    "generations and the solutions' 625-start generalisation score.")
    p.add_argument("--preset", default="literature-dpnv", help="preset (default literature-dpnv)")
    p.add_argument("--lever", action="append", metavar="ATTR=V[/ATTR=V]",
                   help="one variant: attributes of <senmp> or the system set (repeatable)")
    p.add_argument("--runs", type=runs_count, default=50, help="runs per variant (default 50)")
    p.add_argument("--seed0", type=at_least(0), default=101, help="first seed (default 101)")
    p.add_argument("--workers", type=positive, default=1, help="runs at once (default 1)")
    p.add_argument("--epochs", type=positive, help="maximum generations (default: the file's)")
    p.add_argument("--examples", type=Path, help="directory of the thesis files")
    add_output_arguments(p, Path("bench/results/ablation"), "preset")
    p.set_defaults(func=cmd_ablation)
