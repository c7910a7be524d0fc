"""The comparison tables of ``make reproduce`` (issue 11 part 4): bootstrap intervals over places,
the agreement rule and the printed precision, against hand-worked and brute-force cases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from famcli.infra.errors import ParameterError
from famcli.report.comparison import Comparison, bootstrap_ci, decimals_for, printed_tolerance


def test_bootstrap_of_two_places_by_hand():
    # Resamples of [0, 1]: (0,0) (0,1) (1,0) (1,1), equally likely. Means 0, ½, ½, 1: the 30 % and
    # 70 % quantiles are both ½ (P(mean ≤ 0) = ¼ < 0.3, P(mean ≤ ½) = ¾ ≥ 0.7).
    assert bootstrap_ci([0.0, 1.0], "mean", level=0.4) == (0.5, 0.5, 0.5)
    # the 2.5 % and 97.5 % quantiles are the extremes, 0 and 1
    assert bootstrap_ci([0.0, 1.0], "mean") == (0.5, 0.0, 1.0)
    # sample s.d. (n − 1): √½ for the distinct resamples, 0 for the two constant ones
    value, lo, hi = bootstrap_ci([0.0, 1.0], "std")
    assert value == pytest.approx(np.sqrt(0.5)) and lo == 0.0 and hi == pytest.approx(np.sqrt(0.5))
    # every resample of a constant is that constant
    assert bootstrap_ci([3.0] * 7, "mean") == (3.0, 3.0, 3.0)


def test_bootstrap_matches_the_exact_bootstrap_distribution():
    # All 4⁴ = 256 resamples of four places, equally likely: the exact bootstrap distribution of the
    # mean and of the s.d. Each Monte-Carlo bound must be a q-quantile of that exact distribution, up
    # to the sampling error of 20 000 resamples (ε = 0.006 ≈ 5σ at q = 2.5 %):
    # P(stat < bound) ≤ q + ε and P(stat ≤ bound) ≥ q − ε.
    values = np.array([1.0, 2.0, 6.0, 11.0])
    resamples = np.array(list(itertools.product(values, repeat=4)))
    eps = 0.006
    for stat, f in (("mean", lambda a: a.mean(axis=1)), ("std", lambda a: a.std(axis=1, ddof=1))):
        exact = f(resamples)
        value, lo, hi = bootstrap_ci(values, stat, n_resamples=20000, seed=1)
        assert value == pytest.approx(f(values[None])[0])
        for bound, q in ((lo, 0.025), (hi, 0.975)):
            assert np.mean(exact < bound - 1e-9) <= q + eps and np.mean(exact <= bound + 1e-9) >= q - eps
        # and the interval is not trivially wide: the extremes have probability 1/256 each
        assert exact.min() < lo and hi < exact.max()


def test_bootstrap_is_seeded_and_checks_its_input():
    rng = np.random.default_rng(3)
    v = rng.normal(20, 5, 30)
    assert bootstrap_ci(v, seed=4) == bootstrap_ci(v, seed=4)
    assert bootstrap_ci(v, seed=4) != bootstrap_ci(v, seed=5)
    for bad, stat in (([], "mean"), ([1.0], "std"), ([1.0, 2.0], "median")):
        with pytest.raises(ParameterError):
            bootstrap_ci(bad, stat)


def test_printed_tolerance_is_half_the_last_digit():
    assert printed_tolerance("0.076") == pytest.approx(0.0005)
    assert printed_tolerance("6.90%") == pytest.approx(0.005)
    assert printed_tolerance("37.3%") == pytest.approx(0.05)
    assert printed_tolerance("2") == 0.5


def test_agreement_rule_by_hand():
    # thesis 37.3 % stands for [37.25, 37.35]: an interval reaching 37.26 overlaps it, 37.24 does not
    assert Comparison("BoA", "37.3%", 30.0, 25.0, 37.26).agrees
    assert not Comparison("BoA", "37.3%", 30.0, 25.0, 37.24).agrees
    assert Comparison("BoA", "37.3%", 40.0, 37.34, 45.0).agrees
    assert not Comparison("BoA", "37.3%", 40.0, 37.36, 45.0).agrees
    # a count from one map has no interval: it agrees only when equal
    assert Comparison("local optima", "2", 2.0).agrees and not Comparison("local optima", "2", 3.0).agrees


def test_precision_follows_the_interval():
    assert decimals_for(4.15) == 0 and decimals_for(0.95) == 1 and decimals_for(0.03) == 2
    # no interval width: three significant digits of the value
    assert decimals_for(0.0, value=0.0523) == 4 and decimals_for(0.0, value=37.26) == 1
    c = Comparison("BoA average, raw pixels", "37.3%", 37.26, 33.1, 41.4, unit="%")
    assert c.row() == ("BoA average, raw pixels", "37.3%", "37% (33–41)", "yes")
    assert Comparison("Peak ratio", "0.57", 0.6123, 0.5912, 0.6338).row()[2:] == ("0.61 (0.59–0.63)", "no")
    assert Comparison("Local optima", "5", 1.0).row()[2:] == ("1 (one map)", "no")


def test_validation_page_states_the_rule_and_the_setups_the_code_uses():
    import inspect
    from pathlib import Path

    from famcli.reproduce import FULL, QUICK

    page = (Path(__file__).resolve().parent.parent / "docs" / "validation.md").read_text()
    section = page.split("## How `make reproduce` compares with the thesis's tables", 1)[1].split("\n## ", 1)[0]
    n = inspect.signature(bootstrap_ci).parameters["n_resamples"].default
    assert f"replacement {n:,} times (seed 0)" in section
    assert "half a\nunit in its last printed digit" in section or "half a unit in its last printed digit" in section
    nx, ny = (int(v) for v in FULL.hall_grid.split("x"))
    assert nx * ny == 231 and f"{nx}×{ny} = 231 places {FULL.hall_spacing_m:g} m apart" in section
    assert f"--grid {FULL.hall_grid} --spacing {FULL.hall_spacing_m:g}" in section
    assert FULL.sim_room_grid ** 2 == 81 and f"{FULL.sim_room_grid}×{FULL.sim_room_grid} = 81 places 1 m apart" in section
    assert FULL.sim_render_size == "240x160" and "240×160 renders (3:2)" in section
    assert FULL.sim_patches_per_image is None and "36,816 per frame" in section
    assert QUICK.ablations == "blur" and FULL.ablations == "all"
