"""The environments' docstrings say what the code does: layout, channels, arguments, citation."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

from collar_gym.data import CHANNEL_GROUPS, CHANNELS, FT_CHANNELS, UNITS
from collar_gym.envs import CollarScrewEnv, CollarScrewLineEnv
from collar_gym.simulation import MODEL_PATH

ROOT = Path(__file__).resolve().parents[1]
#: Gymnasium's MuJoCo v5 sections, in their order, and the two this project adds.
SECTIONS = [
    "## Description", "## Action Space", "## Observation Space", "## Rewards",
    "## Starting State", "## Episode End", "### Termination", "### Truncation",
    "## Arguments", "## Vectorized environment", "## Citation", "## Version History",
]  # fmt: skip


@pytest.mark.parametrize("env_class", [CollarScrewEnv, CollarScrewLineEnv])
def test_docstring_has_the_v5_sections_in_order(env_class):
    lines = [line.strip() for line in inspect.getdoc(env_class).splitlines()]
    headings = [line for line in lines if re.match(r"#{2,3} ", line)]
    assert headings == SECTIONS


def _channel_rows() -> list[list[str]]:
    doc = inspect.getdoc(CollarScrewEnv)
    rows = [
        [cell.strip() for cell in line.strip().strip("|").split("|")]
        for line in doc.splitlines()
        if re.match(r"\s*\| `\w+` +\|", line)
    ]
    return [row for row in rows if row[0].strip("`") in CHANNELS]


def test_channel_table_matches_channels_py():
    rows = _channel_rows()
    assert [row[0].strip("`") for row in rows] == list(CHANNELS)
    for name, unit, groups, _, where in rows:
        name = name.strip("`")
        assert unit == UNITS[name], name
        listed = {g.strip() for g in groups.split(",")}
        assert listed == {g for g, members in CHANNEL_GROUPS.items() if name in members}, name
        assert ("`ft_site`" in where) == (name in FT_CHANNELS), name


def test_the_sensor_site_of_the_table_is_the_model_s():
    model = Path(MODEL_PATH).read_text()
    assert re.search(r'<force name="ft_force" site="ft_site"/>', model)
    assert re.search(r'<torque name="ft_torque" site="ft_site"/>', model)
    where = {row[0].strip("`"): row[4] for row in _channel_rows()}
    assert all("ft_force" in where[c] for c in ("fx", "fy", "fz"))
    assert all("ft_torque" in where[c] for c in ("mx", "my", "mz"))


def test_arguments_table_lists_every_parameter():
    doc = inspect.getdoc(CollarScrewEnv)
    section = doc[doc.index("## Arguments") : doc.index("## Vectorized environment")]
    documented = re.findall(r"^\| `(\w+)` +\|", section, flags=re.MULTILINE)
    assert documented == list(inspect.signature(CollarScrewEnv).parameters)


def test_citation_is_the_readme_s():
    doc = inspect.getdoc(CollarScrewEnv)
    bibtex = doc[doc.index("@article{") : doc.index("```", doc.index("@article{"))].strip()
    readme = (ROOT / "README.md").read_text()
    citing = readme[readme.index("## Citing") :]
    assert bibtex in citing
    arxiv = re.search(r"arXiv:(\d{4}\.\d{5})", bibtex).group(1)
    assert f"arXiv:{arxiv}" in inspect.getdoc(CollarScrewLineEnv)
