"""How a metric scales with N: power-law and exponential fits, and the paper's regions.

Both models are fitted by least squares in log y (y = c N^alpha: log y linear
in log N; y = c b^N: log y linear in N). They have the same number of
parameters and the same response, so the better fit is the one with the
smaller residual sum of squares in log y; that is also the one with the lower
AIC or BIC. Intervals are 95 % t-intervals of the slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from platoon_core.model.params import FloatArray

#: An exponent within this of an integer n is called "N^n".
EXPONENT_TOLERANCE = 0.35


@dataclass(frozen=True)
class Fit:
    """y ~ coefficient * N^exponent (power) or coefficient * exp(exponent N) (exponential)."""

    model: str
    coefficient: float
    exponent: float
    interval: tuple[float, float]  # 95 % interval of the exponent
    residual: float  # sum of squared residuals of log y
    points: int

    def __call__(self, N: FloatArray) -> FloatArray:
        N = np.asarray(N, dtype=float)
        return self.coefficient * (N**self.exponent if self.model == "power" else np.exp(self.exponent * N))

    def describe(self) -> str:
        low, high = self.interval
        if self.model == "power":
            return f"{self.coefficient:.3g} N^{self.exponent:.2f} (alpha in [{low:.2f}, {high:.2f}])"
        return f"{self.coefficient:.3g} e^({self.exponent:.3f} N) (rate in [{low:.3f}, {high:.3f}])"


def _fit(model: str, regressor: FloatArray, y: FloatArray) -> Fit:
    log_y = np.log(y)
    result = stats.linregress(regressor, log_y)
    residual = float(np.sum((log_y - (result.intercept + result.slope * regressor)) ** 2))
    dof = len(y) - 2
    half = float(stats.t.ppf(0.975, dof) * result.stderr) if dof > 0 else math.inf
    return Fit(model, float(np.exp(result.intercept)), float(result.slope), (result.slope - half, result.slope + half), residual, len(y))


def usable(N: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The points a log fit can use: finite, positive values."""
    N, y = np.asarray(N, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(y) & (y > 0) & np.isfinite(N)
    return N[keep], y[keep]


def fit_power(N: FloatArray, y: FloatArray) -> Fit:
    N, y = usable(N, y)
    return _fit("power", np.log(N), y)


def fit_exponential(N: FloatArray, y: FloatArray) -> Fit:
    N, y = usable(N, y)
    return _fit("exponential", N, y)


def best_fit(N: FloatArray, y: FloatArray) -> tuple[Fit, Fit]:
    """(chosen, rejected): the model with the smaller residual in log y."""
    if len(usable(N, y)[0]) < 3:
        raise ValueError("a scaling fit needs at least three runs with finite, positive values")
    power, exponential = fit_power(N, y), fit_exponential(N, y)
    return (power, exponential) if power.residual <= exponential.residual else (exponential, power)


def growth(fit: Fit) -> str:
    """'bounded', 'linear', 'quadratic', 'cubic', 'N^a' or 'exponential', from a chosen fit."""
    if fit.model == "exponential":
        return "exponential" if fit.interval[0] > 0 else "bounded"
    names = {0: "bounded", 1: "linear", 2: "quadratic", 3: "cubic"}
    nearest = round(fit.exponent)
    if abs(fit.exponent - nearest) <= EXPONENT_TOLERANCE and nearest in names:
        return names[nearest]
    return f"N^{fit.exponent:.2f}"


def predicted_region(hp: float, hd: float) -> tuple[str, str]:
    """The paper's region of (hp, hd) and the scaling it claims there."""
    if hd == 0.0 and hp == 0.0:
        return "B", "quadratic"
    if hd == 0.0 and hp > 0.0:
        return "A", "linear"
    if 0.0 < hd <= hp and hd < 1.0:
        return "C", "exponential"
    if hd >= 1.0 and hd <= hp:
        return "D", "exponential (conjectured)"
    return "E", "unstable beyond a critical N"
