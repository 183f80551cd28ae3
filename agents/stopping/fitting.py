"""Every stopping rule of one formulation fitted on held-out traces (:func:`fit_rules`)."""

from __future__ import annotations

from dataclasses import dataclass

from agents.stopping.baselines import AlwaysMounted, FullLength, fit_abort_at_contact
from agents.stopping.cost_aware import fit_cost_aware
from agents.stopping.formulation import Formulation
from agents.stopping.jams_first import JamsFirst
from agents.stopping.lsmc import fit_lsmc
from agents.stopping.rule import Rule, mean_pin_cost
from agents.stopping.threshold import fit_threshold
from agents.trace_arrays import TraceArrays


def fit_retry_value(
    traces: TraceArrays, formulation: Formulation, fit, rounds: int = 3
) -> tuple[Formulation, Rule]:
    """The pin level's retry value as a fixed point: the mean pin cost of the rule fitted with it.

    :param fit: ``formulation -> rule`` (one of the fitters above).
    :return: the formulation with its retry value, and the rule fitted with it.
    """
    rule = fit(formulation)
    if formulation.name != "pin":
        return formulation, rule
    for _ in range(rounds):
        value = mean_pin_cost(rule, traces, formulation)
        formulation = Formulation(formulation.name, formulation.line, value)
        rule = fit(formulation)
    return formulation, rule


@dataclass
class FittedRules:
    """Every rule of one formulation, fitted on held-out traces.

    :param formulation: the formulation (the pin level's retry value fitted).
    :param rules: the rules, by name.
    :param search: the threshold sweep's table.
    """

    formulation: Formulation
    rules: dict[str, Rule]
    search: list[dict]


def fit_rules(traces: TraceArrays, formulation: Formulation) -> FittedRules:
    """Fit every rule on ``traces`` (beliefs from models that never saw the episodes: the
    training episodes' out-of-fold ones, the final model's on more episodes)."""
    formulation, cost_aware = fit_retry_value(
        traces, formulation, lambda f: fit_cost_aware(traces, f)
    )
    threshold, search = fit_threshold(traces, formulation)
    lsmc = fit_lsmc(traces, formulation)
    rules: dict[str, Rule] = {
        "threshold": threshold,
        "cost_aware": cost_aware,
        "lsmc": lsmc,
        "cost_aware_jams": JamsFirst(cost_aware),
        "lsmc_jams": JamsFirst(lsmc),
        "full_length": FullLength(),
        "full_length_bayes": FullLength(formulation),
        "always_mounted": AlwaysMounted(),
        "abort_at_contact": fit_abort_at_contact(traces, formulation),
    }
    return FittedRules(formulation, rules, search)
