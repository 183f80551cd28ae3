"""Every cost quoted in a docstring is the one :mod:`collar_gym.costs` defines."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from collar_gym.costs import DEFAULT_COSTS, TaskCosts

ROOT = Path(__file__).resolve().parents[1]
M = DEFAULT_COSTS.matrix  # rows: true outcome, columns: verdict (mounted, not_mounted, jammed)
#: (phrase with the number as a group, the value costs.py gives it).
MATRIX_PHRASES = [
    (r"jam (?:called|passed as) mounted\)? ?\(?([\d.]+)", M[2, 0]),
    (r"failed mount (?:called|passed)(?: as)? mounted\)? ?\(?([\d.]+)", M[1, 0]),
    (r"jam called(?: \")? ?not mounted\"?\s+\(?([\d.]+)", M[2, 1]),
    (r"false alarm(?: on a good assembly)? \(?([\d.]+)", M[0, 1]),
    (r"failed mount called jammed ([\d.]+)", M[1, 2]),
]


def _docstrings(relative: str) -> str:
    """The module's docstring and those of its classes and functions, joined."""
    tree = ast.parse((ROOT / relative).read_text())
    nodes = [tree, *(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef | ast.FunctionDef))]
    return "\n".join(ast.get_docstring(n) or "" for n in nodes)


@pytest.mark.parametrize(
    "relative",
    ["collar_gym/envs/collar_screw.py", "collar_gym/costs.py", "classifiers/search.py"],
)
def test_matrix_costs_in_docstrings_match_costs_py(relative):
    text = " ".join(_docstrings(relative).split())
    found = 0
    for phrase, value in MATRIX_PHRASES:
        for match in re.finditer(phrase, text):
            found += 1
            assert float(match.group(1).rstrip(".")) == value, (relative, match.group(0), value)
    assert found, f"{relative} quotes no cost of the matrix"
    assert M[0, 1] == M[0, 2], "a false alarm is quoted as one number: both abort verdicts"


def test_time_and_damage_examples_in_env_docstring_match_costs_py():
    text = " ".join(_docstrings("collar_gym/envs/collar_screw.py").split())
    default = TaskCosts()
    false_alarm = default.matrix[0, 1]
    waiting = re.search(
        r"\(([\d.]+) by default: a (\d+) s recording costs ([\d.]+), under a (\w+) of a false alarm\)",
        text,
    )
    assert waiting, "the time_cost example is gone from the env's docstring"
    per_second, seconds, cost, fraction = waiting.groups()
    assert float(per_second) == default.time_cost
    assert float(seconds) * default.time_cost == pytest.approx(float(cost))
    divisor = {"half": 2, "third": 3, "quarter": 4, "fifth": 5, "sixth": 6}[fraction]
    assert float(cost) < false_alarm / divisor
    damage = re.search(r"\(([\d.]+) by default: (\d+) s on a jam cost a false alarm\)", text)
    assert damage, "the damage_cost example is gone from the env's docstring"
    assert float(damage.group(1)) == default.damage_cost
    assert float(damage.group(2)) * default.damage_cost == pytest.approx(false_alarm)


def test_readme_quotes_the_default_costs():
    text = " ".join((ROOT / "README.md").read_text().split())
    found = 0
    for phrase, value in MATRIX_PHRASES:
        for match in re.finditer(phrase, text):
            found += 1
            assert float(match.group(1).rstrip(".")) == value, (match.group(0), value)
    assert found >= len(MATRIX_PHRASES), "the README's reward section no longer quotes the matrix"
    time_cost = re.search(r"`time_cost` \(([\d.]+)/s\)", text)
    damage_cost = re.search(r"`damage_cost` \(([\d.]+)/s\)", text)
    assert time_cost and float(time_cost.group(1)) == DEFAULT_COSTS.time_cost
    assert damage_cost and float(damage_cost.group(1)) == DEFAULT_COSTS.damage_cost


def bayes_verdict_costs(dataset) -> dict[str, float]:
    """The base rates' Bayes verdict's expected cost on each part of the dataset's split."""
    costs = {}
    for part in ("train", "test", "all"):
        labels = [e.label for e in dataset.split(part)]
        shares = np.bincount(labels, minlength=len(M)) / len(labels)
        costs[part] = float((shares @ M).min())
    return costs


def check_readme_bayes_figures(costs: dict[str, float]) -> None:
    """The README's figures for the Bayes verdict are those of the parts it names."""
    text = " ".join((ROOT / "README.md").read_text().split())
    quoted = re.search(r"Bayes verdict \(([\d.]+) on the default data's test split", text)
    assert quoted, "the README no longer quotes the Bayes verdict's cost on the test split"
    assert float(quoted.group(1)) == round(costs["test"], 2), (quoted.group(0), costs)
    others = re.search(r"test split, ([\d.]+) on its train split and on the whole dataset\)", text)
    assert others, "the README no longer quotes the train split's and the whole dataset's"
    assert float(others.group(1)) == round(costs["train"], 2) == round(costs["all"], 2), costs


@pytest.mark.slow
def test_readme_bayes_verdict_figures_are_the_default_data_s():
    from collar_gym.simulation import default_dataset

    check_readme_bayes_figures(bayes_verdict_costs(default_dataset(progress=False)))
