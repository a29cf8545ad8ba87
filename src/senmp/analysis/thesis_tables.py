"""The thesis's published figures for chapter 8, transcribed: the "thesis column" of every analysis.

Each constant names its source (section, table). Values are exactly as printed, including the
thesis's own rounding; where a printed Mean row does not follow from the printed rows, the
docstring says so (docs/decisions.md, "Chapter 8 analyses").
"""

from __future__ import annotations

from dataclasses import dataclass

# -- Table 5 (§8.1): population size, DPNV, 10 runs per size, success within 1,000 generations --

TABLE5_RUNS = 10
TABLE5_SOLVED: dict[int, int] = {
    2: 0, 4: 0, 6: 1, 8: 2, 10: 7, 12: 10, 14: 9, 16: 8,
    **{n: 10 for n in range(18, 33, 2)},
}
"""Population size N → runs solved (of 10). The thesis prints 2–4 and 18–32 as one row each."""
TABLE5_EVALUATIONS_18_32 = (8083.0, 1027.0)
"""Mean and standard deviation of the evaluations to a solution for N = 18…32 (§8.1 text)."""

# -- Table 6 (§8.2): initial radius offset ro, DPNV, 20 runs per value --------------------------

TABLE6_RUNS = 20
TABLE6_SOLVED: dict[float, int] = {0.0: 20, 0.1: 20, 0.2: 17, 0.3: 14, 0.4: 10, 0.5: 8}
FIG47_SOLVED = {"F1": 14, "F2": 19}
"""Fig. 47 (§8.2): F1 ro = 0.3 (14 of 20 solved); F2 ro = 0 with 0.3 in the normalisation (19)."""

# -- Table 7 (§8.3): normalisation sets, DPV and DPNV, 20 runs per set ---------------------------


@dataclass(frozen=True)
class SolvedGenerations:
    """One row of Tables 7 and 8: percent solved and mean generations, DPV and DPNV."""

    dpv_solved_pct: float
    dpv_generations: float
    dpnv_solved_pct: float
    dpnv_generations: float


TABLE7_RUNS = 20
TABLE7: dict[tuple[str, ...], SolvedGenerations] = {
    (): SolvedGenerations(100, 233, 10, 680),
    ("phase",): SolvedGenerations(100, 80, 95, 534),
    ("phase", "feedback"): SolvedGenerations(100, 165, 100, 215),
    ("phase", "feedback", "tau"): SolvedGenerations(95, 290, 100, 226),
    ("feedback",): SolvedGenerations(90, 224, 90, 383),
    ("tau",): SolvedGenerations(100, 181, 70, 542),
    ("feedback", "tau"): SolvedGenerations(85, 329, 85, 251),
    ("phase", "tau"): SolvedGenerations(100, 148, 95, 370),
}
"""Normalised parameters (θ = phase, φ = feedback, τ = tau) → row, in the thesis's order.
The () row's DPNV 680 generations with 10 % solved is a mean over the solved runs only."""

# -- Table 8 (§8.4): initial σ², DPV and DPNV, 20 runs per value ---------------------------------

TABLE8_RUNS = 20
TABLE8: dict[float, SolvedGenerations] = {
    0.0050: SolvedGenerations(95, 322, 85, 609),
    0.0125: SolvedGenerations(100, 126, 100, 304),
    0.0250: SolvedGenerations(100, 118, 100, 252),
    0.0750: SolvedGenerations(100, 148, 90, 434),
    0.1250: SolvedGenerations(100, 238, 25, 900),
    0.1750: SolvedGenerations(100, 390, 5, 998),
    0.2250: SolvedGenerations(85, 566, 0, 1000),
    0.2750: SolvedGenerations(90, 537, 5, 997),
}
"""Initial σ² → row. The genome and the XML's ``offsetsigma`` store 2σ² (Appendix A), so the
file value of a row is twice its key (σ² = 0.025 is ``offsetsigma='0.050'``). The 0 % row
prints 1,000 generations: unsolved runs count as 1,000 in this table."""


def table8_offsetsigma(sigma2: float) -> float:
    """The ``offsetsigma`` attribute (2σ²) of a Table 8 row."""
    return 2.0 * sigma2


# -- Tables 9–11 (§8.5): synaptic plasticity, 23 adaptation experiments --------------------------


@dataclass(frozen=True)
class PlasticityRow:
    """One experiment of Tables 9–11: the four ratios and the two counts of weight changes
    (No. +ΔW, No. −ΔW; whole numbers except in a Mean row). A ratio over a count of 0 is NaN."""

    pp: float
    pn: float
    nn: float
    np: float
    n_positive: float
    n_negative: float


def _rows(*rows: tuple[float, float, float, float, int, int]) -> tuple[PlasticityRow, ...]:
    return tuple(PlasticityRow(*r) for r in rows)


TABLE9 = _rows(
    (0.43, 0.57, 0.51, 0.49, 131, 154), (0.44, 0.56, 0.47, 0.53, 147, 112),
    (0.37, 0.63, 0.38, 0.62, 149, 139), (0.39, 0.61, 0.41, 0.59, 124, 139),
    (0.46, 0.54, 0.46, 0.54, 131, 115), (0.39, 0.61, 0.43, 0.57, 120, 141),
    (0.30, 0.70, 0.37, 0.63, 145, 112), (0.41, 0.59, 0.50, 0.50, 153, 151),
    (0.35, 0.65, 0.42, 0.57, 155, 160), (0.40, 0.60, 0.45, 0.55, 125, 108),
    (0.35, 0.65, 0.43, 0.57, 123, 119), (0.37, 0.63, 0.48, 0.52, 128, 121),
    (0.36, 0.64, 0.44, 0.56, 138, 113), (0.50, 0.50, 0.49, 0.51, 142, 154),
    (0.44, 0.56, 0.56, 0.44, 110, 118), (0.43, 0.57, 0.47, 0.53, 134, 107),
    (0.50, 0.50, 0.50, 0.50, 100, 70), (0.30, 0.70, 0.30, 0.70, 82, 70),
    (0.39, 0.61, 0.38, 0.62, 74, 73), (0.39, 0.61, 0.49, 0.51, 59, 71),
    (0.47, 0.53, 0.48, 0.52, 88, 73), (0.37, 0.63, 0.37, 0.63, 84, 63),
    (0.31, 0.69, 0.45, 0.55, 71, 78),
)
"""Table 9 (§8.5), experiments 1–23: ΔW over generations 2–100, |ΔW| > 0.01.
As printed: row 9 has nn + np = 0.99; the rows' nn mean is 0.445 where the Mean row prints .46."""

TABLE10 = _rows(
    (0.36, 0.64, 0.41, 0.59, 102, 129), (0.62, 0.38, 0.68, 0.32, 125, 105),
    (0.40, 0.60, 0.42, 0.58, 126, 118), (0.41, 0.59, 0.42, 0.58, 100, 113),
    (0.55, 0.45, 0.58, 0.42, 106, 103), (0.26, 0.74, 0.30, 0.70, 117, 113),
    (0.31, 0.69, 0.33, 0.67, 118, 114), (0.31, 0.69, 0.43, 0.57, 128, 136),
    (0.34, 0.66, 0.32, 0.68, 127, 116), (0.49, 0.51, 0.52, 0.48, 109, 98),
    (0.30, 0.70, 0.36, 0.64, 112, 107), (0.37, 0.63, 0.46, 0.54, 100, 111),
    (0.36, 0.64, 0.46, 0.54, 129, 109), (0.46, 0.54, 0.44, 0.56, 141, 118),
    (0.43, 0.57, 0.60, 0.40, 88, 111), (0.36, 0.64, 0.46, 0.54, 108, 112),
    (0.41, 0.59, 0.43, 0.57, 83, 75), (0.27, 0.73, 0.34, 0.66, 71, 77),
    (0.31, 0.69, 0.43, 0.57, 64, 65), (0.36, 0.64, 0.45, 0.55, 58, 66),
    (0.48, 0.52, 0.54, 0.46, 56, 65), (0.38, 0.62, 0.40, 0.60, 74, 67),
    (0.37, 0.63, 0.56, 0.44, 65, 63),
)
"""Table 10 (§8.5), experiments 1–23: ΔW over generations 2–50, |ΔW| > 0.05."""

TABLE11 = _rows(
    (0.31, 0.69, 0.40, 0.60, 70, 55), (0.32, 0.68, 0.43, 0.57, 71, 68),
    (0.50, 0.50, 0.33, 0.67, 68, 49), (0.45, 0.55, 0.44, 0.56, 60, 64),
    (0.52, 0.48, 0.39, 0.61, 54, 61), (0.62, 0.38, 0.69, 0.31, 63, 52),
    (0.53, 0.47, 0.43, 0.57, 55, 60), (0.52, 0.48, 0.56, 0.44, 79, 72),
    (0.41, 0.59, 0.49, 0.51, 82, 87), (0.48, 0.52, 0.57, 0.43, 64, 70),
    (0.35, 0.65, 0.48, 0.52, 71, 77), (0.35, 0.65, 0.41, 0.59, 63, 85),
    (0.51, 0.49, 0.60, 0.40, 68, 65), (0.39, 0.61, 0.46, 0.54, 89, 99),
    (0.40, 0.60, 0.57, 0.43, 60, 61), (0.44, 0.56, 0.55, 0.45, 85, 67),
    (0.33, 0.67, 0.36, 0.64, 55, 61), (0.37, 0.63, 0.40, 0.60, 43, 52),
    (0.34, 0.66, 0.48, 0.52, 56, 48), (0.24, 0.76, 0.37, 0.63, 38, 51),
    (0.63, 0.37, 0.50, 0.50, 43, 42), (0.42, 0.58, 0.40, 0.60, 38, 42),
    (0.36, 0.64, 0.56, 0.44, 36, 34),
)
"""Table 11 (§8.5), experiments 1–23: ΔW over generations 2–10, |ΔW| > 0.01."""

TABLE9_MEAN = PlasticityRow(0.40, 0.60, 0.46, 0.55, 118, 111)
TABLE10_MEAN = PlasticityRow(0.39, 0.61, 0.45, 0.55, 100, 100)
TABLE11_MEAN = PlasticityRow(0.43, 0.57, 0.47, 0.53, 61, 62)
"""The Mean rows as printed (§8.5, Tables 9–11)."""

PLASTICITY_TABLES: dict[int, tuple[tuple[PlasticityRow, ...], PlasticityRow]] = {
    9: (TABLE9, TABLE9_MEAN), 10: (TABLE10, TABLE10_MEAN), 11: (TABLE11, TABLE11_MEAN),
}
"""Table number → (the 23 experiment rows, the printed Mean row)."""

TABLE9_T = {"pp": -8.73, "nn": -4.51}
"""One-sample t against 0.5 recomputed from the printed Table 9 rows (§8.5 reports only that the
tests reject at α = 0.001); pn and np give +8.73 and +4.49 (row 9's nn + np = 0.99)."""
