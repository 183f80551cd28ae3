"""The benchmark's report and its targets at the edges: figures that are a zero division,
the targets' names and thresholds, the figures' legends."""

from __future__ import annotations

import numpy as np
import pytest

from agents import report_benchmark
from agents.scoring import score
from agents.stopping import Formulation
from agents.trace_arrays import TraceArrays
from classifiers.metrics import task_metrics
from classifiers.report_tables import UNDEFINED_MARK
from collar_gym.data import CLASSES

JAMMED = CLASSES.index("jammed")


def traces(labels: list[int], steps: int = 6) -> TraceArrays:
    """Episodes of ``steps`` 1 s steps, in contact from the first, a jam's onset at 2 s."""
    n = len(labels)
    labels_ = np.array(labels)
    proba = np.full((n, steps, 3), 1 / 3)
    return TraceArrays(
        [f"e{i}" for i in range(n)], labels_, proba, proba.copy(),
        np.tile(np.arange(steps, dtype=float), (n, 1)), np.ones((n, steps), bool),
        np.full(n, steps - 1), np.full(n, float(steps - 1)),
        np.where(labels_ == JAMMED, 2.0, np.nan),
    )  # fmt: skip


def row(cost: float, verdicts: list[int], labels: list[int], ref: str = "full_length[ft]") -> dict:
    """A policy's row as :func:`agents.scoring.score` writes it, from its verdicts."""
    metrics = task_metrics(np.array(labels), np.array(verdicts))
    return metrics | {
        "mean_cost": cost, "cost_ci95": [cost - 0.1, cost + 0.1], "paired_to": ref,
        "paired_cost_difference": [cost - 3.0, cost - 3.5, cost - 2.5],
        "jam_onset_delay": {"median": 1.0, "p90": 1.5}, "earliness": 0.5, "harmonic_mean": 0.5,
        "abort_rate": float(np.mean(np.array(verdicts) != 0)),
    }  # fmt: skip


LABELS = [0, 0, 1, 2]


def test_score_names_the_metrics_that_are_a_zero_division():
    tr = traces(LABELS)
    steps = np.ones(len(LABELS), int)
    summary, _ = score(tr, steps, np.full(len(LABELS), JAMMED), Formulation("single"))
    # it never says "mounted": its mounted precision 0 is 0/0, not a measured 0
    assert summary["mounted_precision"] == 0.0
    assert "mounted_precision" in summary["undefined"]
    assert "jammed_recall" not in summary["undefined"]
    summary, _ = score(tr, steps, np.array(LABELS), Formulation("single"))
    assert summary["undefined"] == []


def test_the_table_marks_a_precision_that_is_undefined():
    policies = {
        "full_length[ft]": row(3.0, [0, 0, 1, 2], LABELS),
        "abort_at_contact": row(11.0, [2, 2, 2, 2], LABELS, ref="full_length[ft]"),
    }
    lines = report_benchmark.table(policies)
    never = next(line for line in lines if line.startswith("| abort_at_contact |"))
    cells = [c.strip() for c in never.strip("|").split("|")]
    assert cells[3] == f"0.000 {UNDEFINED_MARK}"  # mounted precision
    assert cells[4] == "1.000"  # jammed recall: measured
    assert cells[5] == "0.00 / 0.00 / 1.00"  # every recall measured: each class is present
    assert lines[-1] == report_benchmark.UNDEFINED_NOTE
    full = next(line for line in lines if line.startswith("| full_length[ft] |"))
    assert UNDEFINED_MARK not in full
    # a table with no such figure has no note
    assert report_benchmark.UNDEFINED_NOTE not in report_benchmark.table(
        {"full_length[ft]": policies["full_length[ft]"]}
    )


def _results(policies: dict) -> dict:
    """A results file with ``policies`` on both sets, half of the fresh set failing."""
    return {"sets": {name: {"policies": policies, "n_episodes": 4} for name in ("simulated", "test")},
            "failure_rate": {"simulated": 0.5}, "peers_status": "included"}  # fmt: skip


def test_a_policy_that_never_says_mounted_does_not_meet_the_precision_target():
    """Both never say "mounted": 0 >= 0 held, though neither has a precision at all."""
    policies = {
        "full_length[ft]": row(3.0, [2, 2, 1, 2], LABELS),
        "cost_aware[ft]": row(2.0, [2, 2, 2, 2], LABELS),
        "always_mounted": row(3.5, [0, 0, 0, 0], LABELS),
        "abort_at_contact": row(11.0, [2, 2, 2, 2], LABELS),
    }
    results = _results(policies)
    best = report_benchmark.targets(results)["best_early"]
    assert best["policy"] == "cost_aware[ft]"
    assert best["checks"]["mounted_precision_at_least_full_length"] is False
    lines = report_benchmark.tried(results)
    assert "| cost_aware[ft] | 0.67 | undefined | 1.00 | 1.0 |" in lines
    assert "mounted precision no," in lines[-2]


def test_the_targets_names_follow_their_thresholds(monkeypatch):
    policies = {
        "full_length[ft]": row(3.0, [0, 0, 1, 2], LABELS),
        "lsmc[ft]": row(2.8, [0, 0, 1, 2], LABELS),
        "rl_ppo_s0[ft]": row(2.7, [0, 0, 1, 2], LABELS),
        "always_mounted": row(3.5, [0, 0, 0, 0], LABELS),
        "abort_at_contact": row(11.0, [2, 2, 2, 2], LABELS),
    }
    results = _results(policies)
    default = report_benchmark.targets(results)
    assert set(default["best_early"]["checks"]) == {
        "cost_at_most_0.7x_full_length", "paired_ci_below_0",
        "mounted_precision_at_least_full_length", "jammed_recall_at_least_0.95",
        "median_jam_decision_within_2s_of_onset",
    }  # fmt: skip
    assert (
        "abort_rate_within_0.1_of_failure_rate"
        in default["rl"]["agents"]["rl_ppo_s0[ft]"]["checks"]
    )
    monkeypatch.setattr(report_benchmark, "COST_RATIO", 0.95)
    monkeypatch.setattr(report_benchmark, "JAM_DELAY_S", 0.5)
    monkeypatch.setattr(report_benchmark, "ABORT_RATE_GAP", 0.2, raising=False)
    checks = report_benchmark.targets(results)["best_early"]["checks"]
    assert checks["cost_at_most_0.95x_full_length"] is True  # 2.7 / 3.0 = 0.9
    assert checks["median_jam_decision_within_0.5s_of_onset"] is False  # 1.0 s
    rl = report_benchmark.targets(results)["rl"]["agents"]["rl_ppo_s0[ft]"]["checks"]
    assert rl["abort_rate_within_0.2_of_failure_rate"] is True  # 0.5 against 0.5


@pytest.fixture
def drawn(monkeypatch):
    """The figures the benchmark's figure functions save, kept open instead of written."""
    from matplotlib.figure import Figure

    kept: list = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: kept.append(fig))
    monkeypatch.setattr("matplotlib.pyplot.close", lambda *a, **k: None)
    yield kept
    import matplotlib.pyplot as plt

    for fig in kept:
        plt.close(fig)


def test_the_detection_cdfs_name_every_policy_drawn_and_draw_each_apart(tmp_path, drawn):
    """25 policies as the benchmark's rows: the 21st drew as the 11th, and the legend, of the
    last panel alone and inside it, left out policies drawn only in the others and hid the
    lines near t = 0 there (the oracle's and abort_at_contact's jams)."""
    from agents import figures_benchmark

    labels = [0, 1, 2] * 3
    tr = traces(labels)
    decisions = {}
    for j in range(25):
        verdicts = np.full(len(labels), 0 if j in (7, 20) else 2)  # two say only "mounted"
        decisions[f"p{j}"] = (tr, np.full(len(labels), 1 + j % 4), verdicts)
    figures_benchmark.detection_cdfs(decisions, tmp_path / "cdf.png", "title")
    (fig,) = drawn
    assert all(ax.get_legend() is None for ax in fig.axes)  # no legend over a panel's data
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == list(decisions)
    styles = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            styles.setdefault(line.get_label(), set()).add((line.get_color(), line.get_linestyle()))
    assert all(len(s) == 1 for s in styles.values())  # alike in every panel
    assert len({next(iter(s)) for s in styles.values()}) == len(decisions)  # apart


def test_cost_against_earliness_keeps_its_legend_off_the_points(tmp_path, drawn):
    from agents import figures_benchmark

    policies = {f"p{j}": {"mean_cost": 1.0 + j, "cost_ci95": [0.5 + j, 1.5 + j],
                          "earliness": j / 30} for j in range(25)}  # fmt: skip
    sweep = [{"inputs": "ft", "earliness": e, "mean_cost": 2.0} for e in (0.1, 0.9)]
    figures_benchmark.cost_earliness(
        {"policies": policies, "sweep": sweep}, tmp_path / "c.png", "t"
    )
    (fig,) = drawn
    assert fig.axes[0].get_legend() is None
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert texts == ["threshold sweep [ft]", *policies]


def test_the_demo_says_when_deciding_early_costs_more():
    """The best early policy's paired interval entirely above 0 was said to include 0."""
    from agents.demo import pin_level_section

    def with_interval(low: float, high: float) -> str:
        policies = {
            "full_length[ft+kin]": row(2.0, [0, 0, 1, 2], LABELS, ref="full_length[ft+kin]"),
            "cost_aware[ft+kin]": row(2.3, [0, 0, 1, 2], LABELS, ref="full_length[ft+kin]"),
        }
        policies["full_length[ft+kin]"]["paired_cost_difference"] = [0.0, 0.0, 0.0]
        policies["cost_aware[ft+kin]"]["paired_cost_difference"] = [0.3, low, high]
        config = {"rl_seeds": [0], "rl": False, "dqn": False, "peers": False, "inputs": ["ft+kin"]}
        results = {"protocol": {"config": config, "profile": "demo", "n_fitting": 4, "n_deciding": 4},
                   "failure_rate": {"test": 0.5},
                   "sets": {"test": {"n_episodes": 4, "policies": policies}}}  # fmt: skip
        return pin_level_section(results)

    assert "[+0.100, +0.500], entirely above 0: deciding early costs more here" in with_interval(
        0.1, 0.5
    )
    assert "[-0.100, +0.500], which includes 0" in with_interval(-0.1, 0.5)
