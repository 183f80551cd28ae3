"""Stopping rules on calibrated belief traces, fitted on out-of-fold traces, and their costs.

A rule sees, at every step of every episode at once (vectorised over episodes), what an
environment and the streaming belief give a policy: the model's and the calibrated
probabilities, the elapsed time, whether the first contact has been seen (verdicts are
masked before it) and whether this is the recording's last sample; it returns a verdict
(class index) or :data:`WAIT` per episode. :func:`decide` plays a rule over
:class:`~agents.trace_arrays.TraceArrays`; :mod:`agents.batched` plays the same rule
objects through ``CollarScrewLine-v0`` (a test checks both charge the same).

Two cost formulations (:class:`Formulation`), both from :class:`~collar_gym.costs.LineCosts`:
``"pin"`` (an abort is followed by a fresh attempt, manual rework after ``max_aborts``;
:meth:`Formulation.pin_costs`) and ``"single"`` (``CollarScrew-v0``'s matrix). A rule's
verdict is the Bayes verdict under the calibrated belief and the single-attempt matrix
with the retry priced at ``retry_value``: for the pin level that is the pin's own
expected cost, found as a fixed point on the fitting traces (:func:`fit_retry_value`).

Rules (all commit only on a belief after the first contact, and commit the Bayes verdict
at the recording's end if still waiting):

- :class:`Threshold`: the top calibrated class held at >= ``threshold`` for ``k`` steps
  (the sweep of :func:`fit_threshold` picks both);
- :class:`CostAware`: Dachraoui et al.'s Economy rule with both sides measured on the
  fitting traces: per 2 s time bin and belief group (top class x confidence bin), the mean
  realised cost of committing now against the least mean realised cost of committing
  ``h`` steps later, for horizons up to beyond the end (:func:`fit_cost_aware`);
- :class:`LeastSquaresStopping`: least-squares Monte Carlo (Longstaff & Schwartz, 2001):
  backwards in time, the realised cost-to-go under the rule found so far is regressed on
  features of the belief and the time, and so is the cost of stopping now; stop where
  the second is below the first (:func:`fit_lsmc`);
- baselines: :class:`FullLength` (the model's verdict at the recording's end, or the Bayes
  verdict there), :class:`AlwaysMounted`, :class:`AbortAtContact` (the better abort
  verdict at the first contact, chosen on the fitting traces), :class:`Oracle`, and
  :class:`Scheduled` (decisions made elsewhere, e.g. by the aeon peers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.trace_arrays import TraceArrays
from collar_gym.costs import DEFAULT_LINE_COSTS, MOUNTED, LineCosts
from collar_gym.envs.collar_screw_line import retry_plan

#: "Keep watching".
WAIT = -1
#: The (threshold, k) grid of the sweep.
THRESHOLDS: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995)
KS: tuple[int, ...] = (1, 2, 3, 5)
#: Cost-aware look-ahead horizons (s), belief groups' confidence edges, time bin (s).
HORIZONS_S: tuple[float, ...] = (0.3, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 45.0, 60.0, 90.0)
CONFIDENCE_EDGES: tuple[float, ...] = (0.6, 0.8, 0.95)
TIME_BIN = 2.0
#: Seed of the retry attempts drawn when fitting pin-level rules.
FIT_SEED = 7


@dataclass(frozen=True)
class Formulation:
    """How decisions are charged: ``"pin"`` or ``"single"`` (see the module docstring).

    :param name: ``"pin"`` or ``"single"``.
    :param line: the line's constants.
    :param retry_value: the price of the attempt an abort needs, in the Bayes verdict and
        (pin level) in the realised cost of a decision.
    """

    name: str = "pin"
    line: LineCosts = DEFAULT_LINE_COSTS
    retry_value: float = DEFAULT_LINE_COSTS.retry_value

    def __post_init__(self) -> None:
        if self.name not in ("pin", "single"):
            raise ValueError(f"unknown formulation {self.name!r}: expected 'pin' or 'single'")

    @property
    def matrix(self) -> np.ndarray:
        """The single-attempt matrix with the retry priced at :attr:`retry_value`."""
        return LineCosts(
            **{**self.line.__dict__, "retry_value": self.retry_value}
        ).single_attempt_matrix()

    def bayes(self, proba: np.ndarray) -> np.ndarray:
        """The verdict of least expected cost under (..., 3) probabilities."""
        return np.argmin(proba @ self.matrix, axis=-1)

    def attempt_costs(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray
    ) -> np.ndarray:
        """Each attempt's own cost: pin level without the retry, or CollarScrew-v0's reward."""
        if self.name == "pin":
            terms = self.line.attempt_costs(
                traces.labels, verdicts, times, traces.duration, traces.onset
            )
            return sum(terms.values())
        past = np.where(
            np.isnan(traces.onset), 0.0, np.maximum(0.0, times - np.nan_to_num(traces.onset))
        )
        matrix = self.line.single_attempt_matrix()
        return (
            matrix[traces.labels, verdicts]
            + self.line.time_cost * times
            + self.line.damage_cost * past
        )

    def realised(self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray) -> np.ndarray:
        """What a decision costs in the rule's view: its own cost plus, for an abort at the
        pin level, the retry's value."""
        cost = self.attempt_costs(traces, verdicts, times)
        if self.name == "pin":
            cost = cost + np.where(verdicts != MOUNTED, self.retry_value, 0.0)
        return cost

    def pin_costs(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray, plan: np.ndarray
    ) -> np.ndarray:
        """Per pin: pin ``i`` starts with attempt ``i`` and retries with ``plan[i]`` (positions).

        Attempts are added until one is accepted or ``max_aborts`` are aborted (then the
        manual rework). The same decisions per attempt as the environment would reach.
        """
        own = self.attempt_costs(traces, verdicts, times)
        abort = verdicts != MOUNTED
        sequence = np.concatenate([np.arange(len(traces))[:, None], plan], axis=1)
        total = np.zeros(len(traces))
        going = np.ones(len(traces), bool)
        for j in range(self.line.max_aborts):
            a = sequence[:, j]
            total += np.where(going, own[a], 0.0)
            going &= abort[a]
        return total + np.where(going, self.line.manual_rework_cost, 0.0)


def retry_positions(
    traces: TraceArrays, seed: int, line: LineCosts = DEFAULT_LINE_COSTS
) -> np.ndarray:
    """:func:`~collar_gym.envs.retry_plan` as positions in ``traces``: (N, max_aborts - 1)."""
    where = {eid: i for i, eid in enumerate(traces.ids)}
    plan = retry_plan(traces.ids, seed, line.max_aborts)
    return np.array([[where[e] for e in row] for row in plan], dtype=np.int64).reshape(
        len(traces), line.max_aborts - 1
    )


# ---- rules ----------------------------------------------------------------------------


class Rule:
    """A stopping rule over many episodes at once (see the module docstring)."""

    name: str = "rule"

    def reset(self, n: int) -> None:
        """Start ``n`` episodes."""

    def clear(self, rows: np.ndarray) -> None:
        """Restart the episodes of the boolean mask ``rows`` (a new attempt)."""

    def step(
        self, k: np.ndarray, raw: np.ndarray, cal: np.ndarray, t: np.ndarray,
        ready: np.ndarray, at_end: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """Verdicts (n,) or :data:`WAIT` at step ``k`` (n,) of each episode.

        :param raw: (n, 3) the model's probabilities; ``cal``: calibrated.
        :param t: (n,) elapsed seconds; ``ready``: first contact seen; ``at_end``: last sample.
        """
        raise NotImplementedError


@dataclass
class FullLength(Rule):
    """The model's verdict at the recording's end (``bayes``: the Bayes verdict there)."""

    formulation: Formulation | None = None
    name: str = "full_length"

    def __post_init__(self) -> None:
        if self.formulation is not None and self.name == "full_length":
            self.name = "full_length_bayes"

    def step(self, k, raw, cal, t, ready, at_end):
        verdict = raw.argmax(-1) if self.formulation is None else self.formulation.bayes(cal)
        return np.where(at_end, verdict, WAIT)


@dataclass
class AlwaysMounted(Rule):
    """Never abort: every attempt runs to its end and is accepted."""

    name: str = "always_mounted"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(at_end, MOUNTED, WAIT)


@dataclass
class AbortAtContact(Rule):
    """Abort with ``verdict`` at the first step after the first contact."""

    verdict: int = 1
    name: str = "abort_at_contact"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(ready | at_end, self.verdict, WAIT)


@dataclass
class Oracle(Rule):
    """Commit the true outcome at the first step after the first contact (a lower bound)."""

    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    name: str = "oracle"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(ready | at_end, self.labels, WAIT)


@dataclass
class Scheduled(Rule):
    """Decisions made elsewhere: episode ``i`` commits ``verdicts[i]`` at step ``steps[i]``."""

    steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    verdicts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    name: str = "scheduled"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where((k >= self.steps) | at_end, self.verdicts, WAIT)


@dataclass
class Threshold(Rule):
    """Commit the top calibrated class once it has held >= ``threshold`` for ``k`` steps."""

    formulation: Formulation = field(default_factory=Formulation)
    threshold: float = 0.9
    k: int = 3
    name: str = "threshold"

    def reset(self, n):
        self._top = np.full(n, -1)
        self._run = np.zeros(n, np.int64)

    def clear(self, rows):
        self._top[rows], self._run[rows] = -1, 0

    def step(self, k, raw, cal, t, ready, at_end):
        top = cal.argmax(-1)
        high = cal.max(-1) >= self.threshold
        self._run = np.where(high & (top == self._top), self._run + 1, high.astype(np.int64))
        self._top = top
        commit = ready & (self._run >= self.k)
        return np.where(commit, top, np.where(at_end, self.formulation.bayes(cal), WAIT))


def _group(cal: np.ndarray) -> np.ndarray:
    conf = np.searchsorted(CONFIDENCE_EDGES, cal.max(-1), side="right")
    return cal.argmax(-1) * (len(CONFIDENCE_EDGES) + 1) + conf


@dataclass
class CostAware(Rule):
    """Commit the Bayes verdict when its measured cost is at most that of waiting.

    :param now: (bins, groups) mean realised cost of committing now.
    :param later: (bins, groups) least mean realised cost of committing later.
    """

    formulation: Formulation = field(default_factory=Formulation)
    now: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    later: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    name: str = "cost_aware"

    def step(self, k, raw, cal, t, ready, at_end):
        b = np.minimum((t // TIME_BIN).astype(np.int64), len(self.now) - 1)
        g = _group(cal)
        verdict = self.formulation.bayes(cal)
        commit = (ready & (self.now[b, g] <= self.later[b, g])) | at_end
        return np.where(commit, verdict, WAIT)


def lsmc_features(cal: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The regression features of the least-squares rule: (n, 12)."""
    tau = t[:, None] / 60.0
    return np.concatenate(
        [np.ones_like(tau), cal, cal**2, cal * tau, tau, tau**2, np.sqrt(tau)], axis=1
    )


@dataclass
class LeastSquaresStopping(Rule):
    """Stop where the regressed cost of stopping is below the regressed cost-to-go.

    :param stop_coef: (S, 12) per step, coefficients of the cost of stopping now.
    :param wait_coef: (S, 12) per step, coefficients of the cost-to-go.
    """

    formulation: Formulation = field(default_factory=Formulation)
    stop_coef: np.ndarray = field(default_factory=lambda: np.zeros((1, 12)))
    wait_coef: np.ndarray = field(default_factory=lambda: np.zeros((1, 12)))
    name: str = "lsmc"

    def step(self, k, raw, cal, t, ready, at_end):
        kk = np.minimum(k, len(self.stop_coef) - 1)
        phi = lsmc_features(cal, t)
        stop = np.einsum("nd,nd->n", phi, self.stop_coef[kk])
        wait = np.einsum("nd,nd->n", phi, self.wait_coef[kk])
        commit = (ready & (stop <= wait)) | at_end
        return np.where(commit, self.formulation.bayes(cal), WAIT)


# ---- playing a rule on traces ---------------------------------------------------------


def decide(rule: Rule, traces: TraceArrays) -> tuple[np.ndarray, np.ndarray]:
    """Play ``rule`` on every episode: (decision step, verdict) per episode."""
    n, s = traces.raw.shape[:2]
    rule.reset(n)
    steps = np.full(n, -1)
    verdicts = np.zeros(n, np.int64)
    for k in range(s):
        going = steps < 0
        if not going.any():
            break
        out = rule.step(
            np.full(n, k), traces.raw[:, k], traces.cal[:, k], traces.times[:, k],
            traces.ready[:, k], k >= traces.last,
        )  # fmt: skip
        new = going & (out != WAIT)
        steps[new], verdicts[new] = k, out[new]
    return steps, verdicts


def decision_times(traces: TraceArrays, steps: np.ndarray) -> np.ndarray:
    """Elapsed seconds of each episode's decision step."""
    return traces.times[np.arange(len(traces)), steps]


def mean_pin_cost(
    rule: Rule, traces: TraceArrays, formulation: Formulation, plan: np.ndarray
) -> float:
    """The rule's mean cost on ``traces``: per pin (pin level) or per attempt (single)."""
    steps, verdicts = decide(rule, traces)
    times = decision_times(traces, steps)
    if formulation.name == "pin":
        return float(formulation.pin_costs(traces, verdicts, times, plan).mean())
    return float(formulation.attempt_costs(traces, verdicts, times).mean())


# ---- fitting --------------------------------------------------------------------------


def _realised_grid(traces: TraceArrays, formulation: Formulation) -> np.ndarray:
    """(N, S) realised cost of committing the Bayes verdict at each step."""
    n, s = traces.raw.shape[:2]
    verdict = formulation.bayes(traces.cal)
    out = np.empty((n, s))
    for k in range(s):
        out[:, k] = formulation.realised(traces, verdict[:, k], traces.times[:, k])
    return out


def fit_threshold(
    traces: TraceArrays, formulation: Formulation, plan: np.ndarray
) -> tuple[Threshold, list[dict]]:
    """The (threshold, k) of least mean cost on ``traces``, and every pair's cost."""
    search = []
    for threshold in THRESHOLDS:
        for k in KS:
            rule = Threshold(formulation, threshold, k)
            search.append({"threshold": threshold, "k": k,
                           "mean_cost": mean_pin_cost(rule, traces, formulation, plan)})  # fmt: skip
    best = min(search, key=lambda r: (r["mean_cost"], -r["threshold"]))
    return Threshold(formulation, best["threshold"], best["k"]), search


def fit_cost_aware(
    traces: TraceArrays, formulation: Formulation, shrinkage: float = 5.0
) -> CostAware:
    """Measure the cost-aware rule's two tables on ``traces`` (see the module docstring)."""
    realised = _realised_grid(traces, formulation)
    n, s = realised.shape
    step_s = float(np.median(np.diff(traces.times[0, : traces.last[0] + 1]))) if s > 1 else 1.0
    horizons = np.unique(np.maximum(1, np.round(np.array(HORIZONS_S) / step_s)).astype(int))
    n_bins = int(traces.times.max() // TIME_BIN) + 1
    n_groups = 3 * (len(CONFIDENCE_EDGES) + 1)
    sums_now = np.zeros((n_bins, n_groups))
    sums_later = np.zeros((n_bins, n_groups, len(horizons)))
    counts = np.zeros((n_bins, n_groups))
    for i in range(n):
        k = np.arange(traces.last[i] + 1)
        k = k[traces.ready[i, k]]
        if not len(k):
            continue
        then = np.minimum(k[:, None] + horizons[None, :], traces.last[i])
        b = (traces.times[i, k] // TIME_BIN).astype(int)
        g = _group(traces.cal[i, k])
        np.add.at(sums_now, (b, g), realised[i, k])
        np.add.at(sums_later, (b, g), realised[i][then])
        np.add.at(counts, (b, g), 1.0)
    total = counts.sum(axis=1, keepdims=True)
    pooled_now = sums_now.sum(axis=1, keepdims=True) / np.maximum(total, 1.0)
    pooled_later = sums_later.sum(axis=1, keepdims=True) / np.maximum(total, 1.0)[..., None]
    filled = total[:, 0] > 0
    fill = np.maximum.accumulate(np.where(filled, np.arange(n_bins), 0))
    pooled_now, pooled_later = pooled_now[fill], pooled_later[fill]
    now = (sums_now + shrinkage * pooled_now) / (counts + shrinkage)
    later = (sums_later + shrinkage * pooled_later) / (counts + shrinkage)[..., None]
    return CostAware(formulation, now, later.min(axis=2))


def fit_lsmc(
    traces: TraceArrays, formulation: Formulation, ridge: float = 1e-2
) -> LeastSquaresStopping:
    """Least-squares Monte Carlo on ``traces``, backwards from the last step."""
    realised = _realised_grid(traces, formulation)
    n, s = realised.shape
    rows = np.arange(n)
    to_go = realised[rows, traces.last].copy()  # cost-to-go under the rule so far
    d = lsmc_features(traces.cal[:, 0], traces.times[:, 0]).shape[1]
    stop_coef, wait_coef = np.zeros((s, d)), np.zeros((s, d))
    penalty = ridge * np.eye(d)
    penalty[0, 0] = 0.0
    for k in range(s - 2, -1, -1):
        alive = (k < traces.last) & traces.ready[:, k]
        if alive.sum() < 2 * d:
            stop_coef[k], wait_coef[k] = stop_coef[k + 1], wait_coef[k + 1]
            continue
        phi = lsmc_features(traces.cal[alive, k], traces.times[alive, k])
        gram = phi.T @ phi + penalty
        stop_coef[k] = np.linalg.solve(gram, phi.T @ realised[alive, k])
        wait_coef[k] = np.linalg.solve(gram, phi.T @ to_go[alive])
        stop = phi @ stop_coef[k] <= phi @ wait_coef[k]
        idx = np.flatnonzero(alive)[stop]
        to_go[idx] = realised[idx, k]
    stop_coef[s - 1], wait_coef[s - 1] = stop_coef[max(s - 2, 0)], wait_coef[max(s - 2, 0)]
    return LeastSquaresStopping(formulation, stop_coef, wait_coef)


def fit_abort_at_contact(
    traces: TraceArrays, formulation: Formulation, plan: np.ndarray
) -> AbortAtContact:
    """The abort verdict ("not mounted" or "jammed") of least mean cost at the first contact."""
    rules = [AbortAtContact(v) for v in (1, 2)]
    return min(rules, key=lambda r: mean_pin_cost(r, traces, formulation, plan))


def fit_retry_value(
    traces: TraceArrays, formulation: Formulation, plan: np.ndarray, fit, rounds: int = 3
) -> tuple[Formulation, Rule]:
    """The pin level's retry value as a fixed point: the mean pin cost of the rule fitted with it.

    :param fit: ``formulation -> rule`` (one of the fitters above).
    :return: the formulation with its retry value, and the rule fitted with it.
    """
    rule = fit(formulation)
    if formulation.name != "pin":
        return formulation, rule
    for _ in range(rounds):
        value = mean_pin_cost(rule, traces, formulation, plan)
        formulation = Formulation(formulation.name, formulation.line, value)
        rule = fit(formulation)
    return formulation, rule


@dataclass
class FittedRules:
    """Every rule of one formulation, fitted on out-of-fold traces.

    :param formulation: the formulation (the pin level's retry value fitted).
    :param rules: the rules, by name.
    :param search: the threshold sweep's table.
    """

    formulation: Formulation
    rules: dict[str, Rule]
    search: list[dict]


def fit_rules(traces: TraceArrays, formulation: Formulation, seed: int = FIT_SEED) -> FittedRules:
    """Fit every rule on ``traces`` (out-of-fold beliefs of the training episodes)."""
    plan = retry_positions(traces, seed, formulation.line)
    formulation, cost_aware = fit_retry_value(
        traces, formulation, plan, lambda f: fit_cost_aware(traces, f)
    )
    threshold, search = fit_threshold(traces, formulation, plan)
    lsmc = fit_lsmc(traces, formulation)
    rules: dict[str, Rule] = {
        "threshold": threshold,
        "cost_aware": cost_aware,
        "lsmc": lsmc,
        "full_length": FullLength(),
        "full_length_bayes": FullLength(formulation),
        "always_mounted": AlwaysMounted(),
        "abort_at_contact": fit_abort_at_contact(traces, formulation, plan),
    }
    return FittedRules(formulation, rules, search)
