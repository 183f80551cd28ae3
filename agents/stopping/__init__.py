"""Stopping rules on calibrated belief traces, fitted on held-out traces, and their costs.

A rule sees, at every step of every episode at once (vectorised over episodes), what an
environment and the streaming belief give a policy: the model's and the calibrated
probabilities, the elapsed time, whether the first contact has been seen (verdicts are
masked before it) and whether this is the recording's last sample; it returns a verdict
(class index) or :data:`WAIT` per episode. :func:`decide` plays a rule over
:class:`~agents.trace_arrays.TraceArrays`; :mod:`agents.batched` plays the same rule
objects through ``CollarScrewLine-v0`` (a test checks both charge the same).

Two cost formulations (:class:`Formulation`), both from :class:`~collar_gym.costs.LineCosts`:
``"pin"`` (an abort is followed by a fresh attempt, manual rework after ``max_aborts``;
:meth:`Formulation.expected_pins`, the retries integrated out) and ``"single"``
(``CollarScrew-v0``'s matrix). A rule's verdict is the Bayes verdict under the calibrated
belief and the single-attempt matrix with the retry priced at ``retry_value``: for the pin
level that is the pin's own expected cost, found as a fixed point on the fitting traces
(:func:`fit_retry_value`).

Rules (all commit only on a belief after the first contact, and commit the Bayes verdict
at the recording's end if still waiting), one module per family:

- :class:`Threshold` (:mod:`~agents.stopping.threshold`): the top calibrated class held
  at >= ``threshold`` for ``k`` steps (the sweep of :func:`fit_threshold` picks both);
- :class:`CostAware` (:mod:`~agents.stopping.cost_aware`): Dachraoui et al.'s Economy rule
  with both sides measured on the fitting traces: per 2 s time bin and belief group (top
  class x confidence bin), the mean realised cost of committing now against the least mean
  realised cost of committing ``h`` steps later, for horizons up to beyond the end
  (:func:`fit_cost_aware`);
- :class:`LeastSquaresStopping` (:mod:`~agents.stopping.lsmc`): least-squares Monte Carlo
  (Longstaff & Schwartz, 2001): backwards in time, the realised cost-to-go under the rule
  found so far is regressed on features of the belief and the time, and so is the cost of
  stopping now; stop where the second is below the first (:func:`fit_lsmc`);
- :class:`JamsFirst` (:mod:`~agents.stopping.jams_first`): a fitted rule whose only early
  verdict is "jammed", every other one waiting for the recording's end (``cost_aware_jams``,
  ``lsmc_jams``);
- baselines (:mod:`~agents.stopping.baselines`): :class:`FullLength` (the model's verdict
  at the recording's end, or the Bayes verdict there), :class:`AlwaysMounted`,
  :class:`AbortAtContact` (the better abort verdict at the first contact, chosen on the
  fitting traces), :class:`Scheduled` (decisions made elsewhere, e.g. by the aeon peers),
  :class:`Oracle` (the true outcome, scheduled at the first contact) and
  :class:`OracleAtEnd` (the true outcome at the recording's end).

The interface and its play are in :mod:`~agents.stopping.rule`, the costs in
:mod:`~agents.stopping.formulation`, fitting every rule in :mod:`~agents.stopping.fitting`.
"""

from agents.stopping.baselines import (
    AbortAtContact,
    AlwaysMounted,
    FullLength,
    Oracle,
    OracleAtEnd,
    Scheduled,
    fit_abort_at_contact,
)
from agents.stopping.cost_aware import (
    CONFIDENCE_EDGES,
    HORIZONS_S,
    TIME_BIN,
    CostAware,
    fit_cost_aware,
)
from agents.stopping.fitting import FittedRules, fit_retry_value, fit_rules
from agents.stopping.formulation import (
    Formulation,
    PinExpectation,
    PinPlay,
    expected_pins,
    realised_grid,
    retry_positions,
)
from agents.stopping.jams_first import JamsFirst
from agents.stopping.lsmc import LeastSquaresStopping, fit_lsmc, lsmc_features
from agents.stopping.rule import WAIT, Rule, decide, decision_times, mean_pin_cost
from agents.stopping.threshold import KS, THRESHOLDS, Threshold, fit_threshold

__all__ = [
    "CONFIDENCE_EDGES",
    "HORIZONS_S",
    "KS",
    "THRESHOLDS",
    "TIME_BIN",
    "WAIT",
    "AbortAtContact",
    "AlwaysMounted",
    "CostAware",
    "FittedRules",
    "Formulation",
    "FullLength",
    "JamsFirst",
    "LeastSquaresStopping",
    "Oracle",
    "OracleAtEnd",
    "PinExpectation",
    "PinPlay",
    "Rule",
    "Scheduled",
    "Threshold",
    "decide",
    "decision_times",
    "expected_pins",
    "fit_abort_at_contact",
    "fit_cost_aware",
    "fit_lsmc",
    "fit_retry_value",
    "fit_rules",
    "fit_threshold",
    "lsmc_features",
    "mean_pin_cost",
    "realised_grid",
    "retry_positions",
]
