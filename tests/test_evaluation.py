"""The evaluation's metrics against values computed by hand on a few episodes."""

from __future__ import annotations

import numpy as np
import pytest

from agents.calibration import (
    calibrate,
    expected_calibration_error,
    fit_temperature,
    trace_points,
)
from agents.common.belief import apply_temperature
from agents.evaluation import EpisodeResult, mean_ci, summarise
from agents.traces import BeliefTrace


def result(i, label, verdict, t, duration=10.0, cost=0.0, onset=None):
    return EpisodeResult(f"e{i}", label, verdict, t, duration, cost, 0.005 * t, 0.0, onset)


@pytest.fixture
def results():
    return [
        result(0, 0, 0, 10.0),  # mounted, accepted at the end
        result(1, 0, 1, 2.0, cost=1.0),  # false alarm at 2 s
        result(2, 1, 1, 5.0),  # failed mount caught at 5 s
        result(3, 2, 2, 4.0, onset=3.0),  # jam caught 1 s after its onset
        result(4, 2, 0, 10.0, cost=10.0, onset=6.0),  # jam passed as mounted
    ]


def test_summary_by_hand(results):
    s = summarise(results)
    costs = [0.05, 1.01, 0.025, 0.02, 10.05]
    assert s["n_episodes"] == 5
    assert s["mean_cost"] == pytest.approx(np.mean(costs))
    assert s["mean_cost_time"] == pytest.approx(0.005 * 31 / 5)
    # verdicts "mounted" on e0 (right) and e4 (a jam): precision 1/2; jams caught 1 of 2
    assert s["mounted_precision"] == pytest.approx(0.5)
    assert s["jammed_recall"] == pytest.approx(0.5)
    assert s["recall_mounted"] == pytest.approx(0.5)
    assert s["recall_not_mounted"] == pytest.approx(1.0)
    assert s["accuracy"] == pytest.approx(3 / 5)
    # right calls only: mounted at 10 s, not mounted at 5 s, jammed at 4 s (1 s after onset)
    assert s["detection_time"]["mounted"] == {"mean": 10.0, "median": 10.0, "p90": 10.0, "n": 1}
    assert s["detection_time"]["jammed"]["mean"] == pytest.approx(4.0)
    assert s["jam_onset_delay"]["mean"] == pytest.approx(1.0) and s["jam_onset_delay"]["n"] == 1
    earliness = np.array([1.0, 0.2, 0.5, 0.4, 1.0])
    assert s["earliness"] == pytest.approx(earliness.mean())
    assert s["earliness_jammed"] == pytest.approx(0.7)
    acc, late = 0.6, 1 - earliness.mean()
    assert s["harmonic_mean"] == pytest.approx(2 * acc * late / (acc + late))
    assert s["abort_rate"] == pytest.approx(3 / 5)


def test_t_interval_by_hand():
    mean, low, high = mean_ci([1.0, 2.0, 3.0])
    # t(0.975, 2) = 4.3027, s = 1, n = 3
    assert mean == 2.0
    assert high - mean == pytest.approx(4.302653 / np.sqrt(3), rel=1e-5)
    assert low == pytest.approx(2 * mean - high)


def test_ece_by_hand():
    proba = np.array([[0.9, 0.05, 0.05], [0.9, 0.05, 0.05], [0.6, 0.3, 0.1], [0.6, 0.3, 0.1]])
    labels = np.array([0, 1, 0, 0])
    # bin 0.9: accuracy 1/2 vs confidence 0.9 (gap 0.4); bin 0.6: 1 vs 0.6 (gap 0.4)
    assert expected_calibration_error(proba, labels) == pytest.approx(0.4)


def test_ece_counts_a_confidence_of_one_in_the_top_bin():
    proba = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.55, 0.45, 0.0]])
    labels = np.array([0, 1, 0])
    # bin [0.9, 1]: accuracy 1/2 vs confidence 1 (gap 0.5, weight 2/3); bin 0.5: gap 0.45
    assert expected_calibration_error(proba, labels) == pytest.approx((2 * 0.5 + 0.45) / 3)


def test_ece_of_nothing_is_refused_not_nan():
    with pytest.raises(ValueError, match="got 0 of total weight 0"):
        expected_calibration_error(np.zeros((0, 3)), np.zeros(0, np.int64))
    with pytest.raises(ValueError, match="got 1 of total weight 0"):
        expected_calibration_error(np.full((1, 3), 1 / 3), np.zeros(1, np.int64), weights=[0.0])


def test_trace_points_weigh_each_episode_one_over_its_ready_steps():
    long = BeliefTrace("a", 0, np.arange(4.0), np.full((4, 3), 1 / 3), 4.0,
                       ready=np.array([False, True, True, True]))  # fmt: skip
    short = BeliefTrace("b", 2, np.zeros(1), np.full((1, 3), 1 / 3), 1.0)
    never = BeliefTrace("c", 1, np.zeros(2), np.full((2, 3), 1 / 3), 2.0, ready=np.zeros(2, bool))
    proba, labels, weights = trace_points([long, short, never])
    assert labels.tolist() == [0, 0, 0, 2]  # the priors before ready and "c" carry nothing
    np.testing.assert_allclose(weights, [1 / 3, 1 / 3, 1 / 3, 1.0])
    assert proba.shape == (4, 3)
    with pytest.raises(ValueError, match="no validation step"):
        trace_points([never])


def test_temperature_recovers_overconfidence():
    rng = np.random.default_rng(0)
    true_logits = rng.normal(size=(4000, 3)) * 1.5
    p_true = apply_temperature(np.exp(true_logits), 1.0)
    labels = np.array([rng.choice(3, p=p) for p in p_true])
    overconfident = apply_temperature(p_true, 0.5)  # logits doubled
    assert fit_temperature(overconfident, labels) == pytest.approx(2.0, rel=0.1)
    # one single-step trace per sample: calibrate() weighs every episode equally
    traces = [
        BeliefTrace(f"e{i}", int(y), np.zeros(1), p[None], 1.0)
        for i, (y, p) in enumerate(zip(labels, overconfident, strict=True))
    ]
    report = calibrate(traces)
    assert report["temperature"] == pytest.approx(2.0, rel=0.1)
    assert report["ece_after"] < report["ece_before"]
    assert report["nll_after"] < report["nll_before"]


def test_bias_corrected_scaling_undoes_a_prior_shift():
    from agents.calibration import fit_bias_corrected

    rng = np.random.default_rng(1)
    true_logits = rng.normal(size=(4000, 3)) * 2.0
    p_true = apply_temperature(np.exp(true_logits), 1.0)
    labels = np.array([rng.choice(3, p=p) for p in p_true])
    shifted = apply_temperature(p_true, 1.0, bias=np.array([0.0, 1.0, 2.0]))  # rare classes boosted
    temperature, bias = fit_bias_corrected(shifted, labels)
    assert temperature == pytest.approx(1.0, abs=0.1)
    assert bias == pytest.approx([0.0, -1.0, -2.0], abs=0.15)


def test_the_report_table_marks_a_zero_division_instead_of_a_measured_zero(results):
    from agents.report import policy_table
    from agents.report_benchmark import UNDEFINED_NOTE
    from classifiers.report_tables import UNDEFINED_MARK

    # aborts every attempt: no "mounted" verdict, so its mounted precision is 0/0
    aborts = summarise([result(i, r.label, 2, 1.0) for i, r in enumerate(results)])
    table = policy_table({"measured": summarise(results), "aborts": aborts}).splitlines()
    header = [c.strip() for c in table[0].strip("|").split("|")]
    measured, aborting = ([c.strip() for c in row.strip("|").split("|")] for row in table[2:4])
    precision, recall = header.index("mounted precision"), header.index("mounted recall")
    assert measured[precision] == "0.500" and UNDEFINED_MARK not in table[2]
    assert aborting[precision] == f"0.000 {UNDEFINED_MARK}"
    assert aborting[recall] == "0.000"  # a measured 0: mounted episodes were all aborted
    assert table[-1] == UNDEFINED_NOTE
    assert UNDEFINED_NOTE not in policy_table({"measured": summarise(results)})


def test_a_policy_without_a_right_call_of_a_class_stays_in_that_panel_s_legend(results):
    import matplotlib.pyplot as plt

    from agents.figures import detection_figure

    # threshold calls every episode "mounted": right on e0 only, no right call of the others
    episodes = {"threshold": [result(i, r.label, 0, 1.0) for i, r in enumerate(results)],
                "full_length": results}  # fmt: skip
    fig = detection_figure(episodes, "test set")
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert all(ax.get_xlim() == (0.0, 10.0) for ax in fig.axes)  # the recordings' 10 s
    plt.close(fig)
    assert legends[0] == ["threshold (n=2)", "full_length (n=1)"]  # e0, e1; e0
    assert legends[2] == ["threshold (n=0)", "full_length (n=1)"]  # jams: e3 only
    assert all("rl" not in " ".join(labels) for labels in legends)  # not played: not drawn


def test_the_cost_figure_tells_coinciding_policies_and_thresholds_apart(results):
    import matplotlib.pyplot as plt

    from agents.figures import cost_earliness_figure

    accepts = summarise([result(i, r.label, 0, 10.0) for i, r in enumerate(results)])
    points = {"rl": accepts, "always_mounted": accepts, "full_length": summarise(results)}
    curve = [{"threshold": t, "earliness": 0.1, "mean_cost": 2.0} for t in (0.5, 0.6)]
    curve += [{"threshold": t, "earliness": 1.0, "mean_cost": 3.0} for t in (0.9, 0.95, 0.99)]
    fig = cost_earliness_figure(curve, points, "test set")
    ax = fig.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    notes = sorted(t.get_text() for t in ax.texts)
    plt.close(fig)
    cost = f"{accepts['mean_cost']:.3f}"
    # the agent drawn under always_mounted is still read off its legend entry
    assert f"rl: {cost} at 1.00" in legend and f"always_mounted: {cost} at 1.00" in legend
    assert notes == ["0.5, 0.6", "0.9–0.99"]  # one label for the thresholds that share a point
