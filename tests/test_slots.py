"""Trial slots: which trial may start, which slot it draws from, and what a study still needs."""

from __future__ import annotations

import optuna
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from classifiers.models import MODELS, build_model, default_params, search_space
from classifiers.slots import (
    TPE_STARTUP,
    Surplus,
    attempt,
    claim_slot,
    slot_sampler,
    slot_state,
    uncounted,
)

optuna.logging.set_verbosity(optuna.logging.WARNING)


def _trials(*rows: tuple[TrialState, dict]) -> list[optuna.trial.FrozenTrial]:
    """Trials numbered 0, 1, ... in the given states with the given user attributes."""
    study = optuna.create_study()
    for state, attrs in rows:
        if state == TrialState.RUNNING:
            trial = study.ask()
            for k, v in attrs.items():
                trial.set_user_attr(k, v)
        else:
            value = 0.5 if state == TrialState.COMPLETE else None
            study.add_trial(create_trial(state=state, value=value, user_attrs=attrs))
    return study.get_trials()


C, P, F, R = TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL, TrialState.RUNNING


def test_a_new_trial_takes_the_slot_a_failed_one_left():
    trials = _trials((C, {"slot": 0}), (F, {"slot": 1}), (C, {"slot": 2}))
    assert claim_slot(trials, 3, 3, None) == 1


def test_when_lower_trials_hold_every_slot_the_trial_is_surplus():
    trials = _trials((C, {"slot": 0}), (R, {"slot": 1}))
    with pytest.raises(Surplus):
        claim_slot(trials, 2, 2, None)
    # trials set aside do not hold slots
    trials = _trials(
        (C, {"slot": 0}), (P, {"slot": 1, "over_budget": True}), (P, {"slot": 1, "surplus": True})
    )
    assert claim_slot(trials, 3, 2, None) == 1


def test_a_lower_trial_that_has_not_recorded_its_slot_is_counted_as_taking_the_first_free():
    trials = _trials((R, {}), (C, {"slot": 0}))  # trial 1 recorded slot 0 before trial 0 did
    assert claim_slot(trials, 2, 4, None) == 2
    assert claim_slot(trials[:1], 1, 4, None) == 1


def test_a_retry_keeps_its_slot_and_higher_trials_are_ignored():
    trials = _trials((C, {"slot": 0}), (F, {"slot": 1}), (R, {"slot": 2}), (C, {"slot": 1}))
    assert claim_slot(trials, 3, 4, 1) == 1
    assert claim_slot(trials, 1, 4, None) == 1  # trial 1 sees only trial 0


def test_over_budget_draws_of_a_slot_count_as_attempts():
    trials = _trials(
        (P, {"slot": 0, "over_budget": True}),
        (P, {"slot": 0, "over_budget": True}),
        (C, {"slot": 1}),
    )
    assert attempt(trials, 3, 0) == 2 and attempt(trials, 1, 0) == 1 and attempt(trials, 3, 1) == 0


def test_slot_state_counts_what_a_study_needs():
    trials = _trials((C, {}), (P, {}), (P, {"over_budget": True}), (R, {}), (F, {}))
    state = slot_state(trials, 4)
    assert (state.finished, state.running, state.waiting, state.free) == (2, 1, 0, 1)
    assert state.startable and not state.complete
    assert not slot_state(trials, 3).startable and not slot_state(trials, 3).complete
    assert slot_state(trials, 2).complete and not slot_state(trials, 2).startable


def test_a_slot_draws_the_same_configuration_whoever_draws_it():
    def draw(seed, slot, n):
        study = optuna.create_study(sampler=slot_sampler(seed, slot, n))
        return study.ask({"x": FloatDistribution(0, 1)}).params["x"]

    assert draw(0, 3, 0) == draw(0, 3, 0)
    assert len({draw(0, 3, 0), draw(0, 4, 0), draw(0, 3, 1), draw(1, 3, 0)}) == 4


def test_draws_over_the_budget_do_not_end_tpes_random_start():
    # TPE counts every finished trial towards its random start: 10 draws set aside over the
    # budget made slot 1's draw a modelled one, which depends on the study's history
    space = {"x": FloatDistribution(0, 1)}

    def draw(study, skipped):
        study.sampler = slot_sampler(0, 1, 0, skipped=skipped)
        return study.ask(space).params["x"]

    fresh = draw(optuna.create_study(), 0)
    crowded = optuna.create_study()
    for _ in range(TPE_STARTUP):
        trial = crowded.ask(space)
        trial.set_user_attr("over_budget", True)
        crowded.tell(trial, state=optuna.trial.TrialState.PRUNED)
    assert uncounted(crowded.trials) == TPE_STARTUP
    assert draw(crowded, uncounted(crowded.trials)) == fresh
    assert draw(crowded, 0) != fresh  # without the correction: TPE's model


@pytest.mark.parametrize("model", list(MODELS))
def test_slot_0_starts_from_the_models_defaults_inside_table_1(model, recwarn):
    defaults = default_params(model)

    def draw(slot, n):
        study = optuna.create_study(sampler=slot_sampler(0, slot, n, defaults))
        return search_space(model, study.ask())

    first = draw(0, 0)
    assert first == {k: defaults[k] for k in first}
    assert not [w for w in recwarn if "out of range" in str(w.message)]
    assert draw(0, 1) != first and draw(1, 0) != first  # a retry or another slot draws
    assert build_model(model, first, 6, 50).n_params > 0
