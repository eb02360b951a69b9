"""Repeated measurements (median and spread) and the power-law fit of cost against size."""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

import numpy as np

__all__ = ["Spread", "PowerLaw", "fit_power_law"]


@dataclass(frozen=True)
class Spread:
    """Repeated rates of one measurement: the median, the lowest and highest, every run."""

    median: float
    low: float
    high: float
    runs: tuple[float, ...]

    @classmethod
    def of(cls, runs) -> "Spread":
        runs = tuple(float(r) for r in runs)
        return cls(statistics.median(runs), min(runs), max(runs), runs)

    @property
    def relative(self) -> float:
        """(high - low) / median: the spread as a fraction of the median."""
        return (self.high - self.low) / self.median if self.median > 0 else float("nan")

    def as_dict(self) -> dict:
        return {"median": self.median, "min": self.low, "max": self.high, "runs": list(self.runs)}

    def text(self, digits: int = 0) -> str:
        return f"{self.median:.{digits}f} ({self.low:.{digits}f}-{self.high:.{digits}f})"


@dataclass(frozen=True)
class PowerLaw:
    """cost = coefficient * size**exponent, fitted in log-log by least squares."""

    exponent: float
    coefficient: float
    sizes: tuple[float, ...]  # the sizes fitted

    def __call__(self, size):
        return self.coefficient * np.asarray(size, dtype=float) ** self.exponent

    def as_dict(self) -> dict:
        return {"exponent": self.exponent, "coefficient": self.coefficient, "sizes": list(self.sizes)}


def fit_power_law(sizes, costs) -> PowerLaw | None:
    """The least-squares line through (log size, log cost); None for fewer than 2 sizes."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.log(np.asarray(costs, dtype=float))
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2 or np.ptp(x[ok]) == 0:
        return None
    p, c = np.polyfit(x[ok], y[ok], 1)
    return PowerLaw(float(p), float(math.exp(c)), tuple(float(s) for s in np.asarray(sizes)[ok]))
