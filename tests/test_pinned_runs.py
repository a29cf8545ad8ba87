"""Pinned behaviour: short runs of the thesis, benchmark and CMA-ES files (and one Gymnasium
example) end in the ensembles they ended in when the pins were recorded.

A restructuring that keeps behaviour unchanged keeps every ``final_population_sha256`` below.
Bit equality is only claimed between runs through the same compiled code: the pins hold for
the platform they were recorded on (``PINNED_ON``); elsewhere (another libm, CPU target, NumPy,
Numba, pycma or Gymnasium) each file is still run twice and must agree with itself, and the
comparison with the literal is skipped, saying so.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from pathlib import Path

import pytest

from senmp.config import load_config
from senmp.run import Run

ROOT = Path(__file__).resolve().parents[1]
SEED = 19
PINNED_GLOBS = ("examples/thesis/*.xml", "examples/benchmark/*.xml", "examples/cmaes/*.xml")
EXTRA_PINNED = ("examples/gymnasium/cartpole.xml",)

# Recorded at commit 19f7b15 (main before the issue-19 restructuring), for each FILE and E below,
# with the command line (no Python API involved):
#   PYTHONPATH=$PWD/src python -m senmp.cli run FILE --seed 19 --epochs E --out D --quiet
# the value being "final_population_sha256" of D/summary.json. The tests run the same through
# `Run(load_config(FILE).with_epochs(E), seed=19, workers=1).run()` in-process (results do not
# depend on the number of processes; the command line's default of all cores gives these too).
# cartpole.xml is solved in generation 1 (stopifoptimal), so it pins one generation.
# Only re-pin for a deliberate, explained change of behaviour, never to make this test pass.
PINNED: dict[str, tuple[int, str]] = {
    "examples/thesis/xor.xml":
        (10, "650e52485f3328e8c43640ad8b148d0b0e0d3aa0506107870ff0de2b91887821"),
    "examples/thesis/dpv.xml":
        (8, "d1170602656b792eba67cccf88788de159c7b8287e6c30d39abf6704b2b83021"),
    "examples/thesis/dpnv.xml":
        (8, "063247910942dba8afa8bc8c3ca22dce79c2692938fa833c1dab1336b9185af4"),
    "examples/thesis/adaptation-20.xml":
        (3, "9a559c0377c411e88aea7796903d7cf09bf51edb643374508b2cca2b7dc2ba5d"),
    "examples/thesis/adaptation-30.xml":
        (3, "a63210dac08d2f267522ac180c93cee42ba8bef2a5df26390ee5064346bc3284"),
    "examples/thesis/navigation.xml":
        (2, "2bf3615567528e2c06f2351040f419a0bf5e2e08950eb7e9144a4dadac122579"),
    "examples/thesis/navigation-real.xml":
        (2, "ffb2eaa1970ca523a3db4a97c221104fb94a4941b89478102d540299a7a56d32"),
    "examples/benchmark/literature-dpv.xml":
        (8, "7aeace7b58357afac9773ec66d48cfaba2439baeae7f6f852399059ba3b83c6d"),
    "examples/benchmark/literature-dpnv.xml":
        (8, "933434cd691ec961e4dbc182df52b78eeb97c4fa811e5a0bedf86c5ff22acd27"),
    "examples/cmaes/xor-cmaes.xml":
        (10, "b48f08d308b66d751ab4e8e3d4d2c70ddccf58db34f221c0de6349814e57719e"),
    "examples/gymnasium/cartpole.xml":
        (2, "bbac8f5b6e071046cd2f1e873489cc4c0880a02e550bc5a38e64c2feadc677f5"),
}

# What the compiled code paths depend on, as `fingerprint()` gave it where the pins were made.
PINNED_ON = ("Linux x86_64 glibc-2.36 cpu=znver4 python-3.11 numpy-2.4.6 numba-0.68.1 "
             "llvmlite-0.50.0 cma-4.6.0 gymnasium-1.4.0")


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "none"


def fingerprint() -> str:
    """The platform, the CPU Numba compiles for and the versions of the numerical libraries:
    the same fingerprint means the same compiled code, where bit equality is meaningful."""
    import llvmlite.binding

    libc, libc_version = platform.libc_ver()
    return (f"{platform.system()} {platform.machine()} {libc or 'libc'}-{libc_version or '?'} "
            f"cpu={llvmlite.binding.get_host_cpu_name()} "
            f"python-{sys.version_info.major}.{sys.version_info.minor} "
            + " ".join(f"{dist}-{_version(dist)}"
                       for dist in ("numpy", "numba", "llvmlite", "cma", "gymnasium")))


def _sha(relative: str, epochs: int, seed: int = SEED) -> tuple[str, int]:
    config = load_config(ROOT / relative).with_epochs(epochs)
    summary = Run(config, seed=seed, workers=1).run()
    return summary["final_population_sha256"], summary["generations"]


def test_every_thesis_benchmark_and_cmaes_file_is_pinned() -> None:
    present = {p.relative_to(ROOT).as_posix() for g in PINNED_GLOBS for p in ROOT.glob(g)}
    present |= {p for p in EXTRA_PINNED if (ROOT / p).exists()}
    assert present, "no example files found"
    assert sorted(present - PINNED.keys()) == [], "example files without a pinned run"
    assert sorted(PINNED.keys() - present) == [], "pins of files that no longer exist"


@pytest.mark.parametrize("relative", sorted(PINNED))
def test_short_run_ends_in_the_pinned_ensemble(relative: str) -> None:
    epochs, pinned = PINNED[relative]
    sha, generations = _sha(relative, epochs)
    here = fingerprint()
    if here != PINNED_ON:
        again, _ = _sha(relative, epochs)
        assert again == sha, f"{relative}: two runs with seed {SEED} differ"
        pytest.skip(f"pinned on another platform ({PINNED_ON}; this is {here}): the run "
                    f"agrees with itself, the pinned value is not compared")
    assert 1 <= generations <= epochs
    assert sha == pinned, (
        f"{relative} (seed {SEED}, {epochs} epochs): final_population_sha256 {sha} differs "
        f"from the pinned {pinned}: the behaviour changed")


def test_the_same_seed_gives_the_same_ensemble_and_another_seed_another() -> None:
    first, _ = _sha("examples/thesis/xor.xml", 10)
    second, _ = _sha("examples/thesis/xor.xml", 10)
    other, _ = _sha("examples/thesis/xor.xml", 10, seed=SEED + 1)
    assert first == second
    assert other != first  # the hash sees the seed: the pins are not vacuous
