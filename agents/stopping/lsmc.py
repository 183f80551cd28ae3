"""Least-squares Monte Carlo stopping (Longstaff & Schwartz, 2001) on belief traces.

Backwards in time, the realised cost-to-go under the rule found so far is regressed on
features of the belief and the time, and so is the cost of stopping now; the rule stops
where the second is below the first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.stopping.formulation import Formulation, realised_grid
from agents.stopping.rule import WAIT, Rule
from agents.trace_arrays import TraceArrays

#: Columns of :func:`lsmc_features`: a constant, the three probabilities, their squares and
#: their products with the time, and three functions of the time.
N_FEATURES = 13


def lsmc_features(cal: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The regression features of the least-squares rule: (n, :data:`N_FEATURES`)."""
    tau = t[:, None] / 60.0
    return np.concatenate(
        [np.ones_like(tau), cal, cal**2, cal * tau, tau, tau**2, np.sqrt(tau)], axis=1
    )


@dataclass
class LeastSquaresStopping(Rule):
    """Stop where the regressed cost of stopping is below the regressed cost-to-go.

    :param stop_coef: (S, :data:`N_FEATURES`) per step, coefficients of the cost of stopping now.
    :param wait_coef: (S, :data:`N_FEATURES`) per step, coefficients of the cost-to-go.
    :param last_fitted: the last step whose regressions were fitted (None: every step): past
        it too few fitting episodes ran on, the fit took them to wait, and so does the rule
        (their coefficients are zeros, on which "stop <= wait" would commit at once).
    """

    formulation: Formulation = field(default_factory=Formulation)
    stop_coef: np.ndarray = field(default_factory=lambda: np.zeros((1, N_FEATURES)))
    wait_coef: np.ndarray = field(default_factory=lambda: np.zeros((1, N_FEATURES)))
    last_fitted: int | None = None
    name: str = "lsmc"

    def regressed(
        self, k: np.ndarray, cal: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The regressed cost of stopping now and cost-to-go, each (n,), at steps ``k``
        (past the last fitted step, the last's coefficients) with beliefs ``cal`` (n, 3) at
        times ``t`` (n,)."""
        kk = np.minimum(k, len(self.stop_coef) - 1)
        phi = lsmc_features(cal, t)
        return (np.einsum("nd,nd->n", phi, self.stop_coef[kk]),
                np.einsum("nd,nd->n", phi, self.wait_coef[kk]))  # fmt: skip

    def step(self, k, raw, cal, t, ready, at_end):
        stop, wait = self.regressed(k, cal, t)
        fitted = True if self.last_fitted is None else k <= self.last_fitted
        commit = (ready & fitted & (stop <= wait)) | at_end
        return np.where(commit, self.formulation.bayes(cal), WAIT)


def fit_lsmc(
    traces: TraceArrays, formulation: Formulation, ridge: float = 1e-2
) -> LeastSquaresStopping:
    """Least-squares Monte Carlo on ``traces``, backwards from the last step."""
    realised = realised_grid(traces, formulation)
    n, s = realised.shape
    rows = np.arange(n)
    to_go = realised[rows, traces.last].copy()  # cost-to-go under the rule so far
    d = N_FEATURES
    stop_coef, wait_coef = np.zeros((s, d)), np.zeros((s, d))
    penalty = ridge * np.eye(d)
    penalty[0, 0] = 0.0
    last_fitted = -1  # no step fitted yet: the rule waits everywhere but at the end
    for k in range(s - 2, -1, -1):
        alive = (k < traces.last) & traces.ready[:, k]
        if alive.sum() < 2 * d:
            stop_coef[k], wait_coef[k] = stop_coef[k + 1], wait_coef[k + 1]
            continue
        last_fitted = max(last_fitted, k)
        phi = lsmc_features(traces.cal[alive, k], traces.times[alive, k])
        gram = phi.T @ phi + penalty
        stop_coef[k] = np.linalg.solve(gram, phi.T @ realised[alive, k])
        wait_coef[k] = np.linalg.solve(gram, phi.T @ to_go[alive])
        stop = phi @ stop_coef[k] <= phi @ wait_coef[k]
        idx = np.flatnonzero(alive)[stop]
        to_go[idx] = realised[idx, k]
    stop_coef[s - 1], wait_coef[s - 1] = stop_coef[max(s - 2, 0)], wait_coef[max(s - 2, 0)]
    return LeastSquaresStopping(formulation, stop_coef, wait_coef, last_fitted)
