"""The transcribed thesis tables agree with what the thesis's text says about them (§8.1–8.5)."""

from __future__ import annotations

from senmp.analysis.thesis_tables import (
    FIG47_SOLVED,
    PLASTICITY_TABLES,
    TABLE5_SOLVED,
    TABLE6_SOLVED,
    TABLE7,
    TABLE8,
    table8_offsetsigma,
)


def test_table5_sizes_and_the_text():
    assert sorted(TABLE5_SOLVED) == list(range(2, 33, 2))
    # §8.1: "when the population size is 18 or greater, SENMP always finds a solution"
    assert all(TABLE5_SOLVED[n] == 10 for n in range(18, 33, 2))
    assert TABLE5_SOLVED[16] == 8 and TABLE5_SOLVED[4] == 0


def test_table6_and_fig47():
    assert list(TABLE6_SOLVED) == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    # §8.2: F1 is ro = 0.3 (14 of 20, as Table 6's row), F2 19 of 20
    assert FIG47_SOLVED == {"F1": TABLE6_SOLVED[0.3], "F2": 19}


def test_table7_and_its_caption():
    assert len(TABLE7) == 8
    # caption: DPV best with θ only, 80 generations; DPNV best with θ and φ, 215 generations
    assert min(TABLE7.values(), key=lambda r: r.dpv_generations) == TABLE7[("phase",)]
    assert TABLE7[("phase",)].dpv_generations == 80
    best = min((r for r in TABLE7.values() if r.dpnv_solved_pct == 100),
               key=lambda r: r.dpnv_generations)
    assert best == TABLE7[("phase", "feedback")] and best.dpnv_generations == 215


def test_table8_and_the_text():
    assert list(TABLE8) == [0.0050, 0.0125, 0.0250, 0.0750, 0.1250, 0.1750, 0.2250, 0.2750]
    # §8.4: with σ² = 0.025 all 20 solved, fewest generations: 118 DPV, 252 DPNV
    row = TABLE8[0.0250]
    assert (row.dpv_solved_pct, row.dpv_generations) == (100, 118)
    assert (row.dpnv_solved_pct, row.dpnv_generations) == (100, 252)
    assert table8_offsetsigma(0.025) == 0.05  # the files' offsetsigma='0.050'


def test_plasticity_rows_are_ratios_that_sum_to_one():
    for number, (rows, _) in PLASTICITY_TABLES.items():
        assert len(rows) == 23
        for i, r in enumerate(rows, 1):
            assert abs(r.pp + r.pn - 1) < 1e-9, (number, i)
            # as printed, Table 9 row 9 has nn 0.42 and np 0.57
            assert abs(r.nn + r.np - 1) < 1e-9 or (number, i) == (9, 9), (number, i)
