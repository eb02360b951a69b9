"""The bench's statistics: spreads and the power-law fit."""

import numpy as np

from chahan.bench.timing import Spread, fit_power_law
from chahan.bench.workloads import scenario_controls


def test_power_law_fit_recovers_the_exponent():
    sizes = np.array([331, 1261, 7651, 30301], dtype=float)
    fit = fit_power_law(sizes, 3e-7 * sizes ** 1.1)
    assert abs(fit.exponent - 1.1) < 1e-12 and abs(fit.coefficient / 3e-7 - 1) < 1e-9
    assert fit_power_law([100], [1.0]) is None


def test_spread_is_median_and_range():
    s = Spread.of([3.0, 1.0, 2.0, 10.0])
    assert (s.median, s.low, s.high) == (2.5, 1.0, 10.0) and s.runs == (3.0, 1.0, 2.0, 10.0)


def test_scenario_loops_when_shorter_than_asked():
    one = scenario_controls("reversals", 1 / 60, 720)
    two = scenario_controls("reversals", 1 / 60, 1500)
    assert len(two) == 1500
    assert np.array_equal(two[720].orientation, one[0].orientation)
