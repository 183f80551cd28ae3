"""The loader of the public layout: tolerance, every bad input, skip mode (writing: test_write.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from collar_gym.data import COLUMNS, DataError, Outcome, load_dataset
from collar_gym.data.episode_file import read_episode_file
from collar_gym.data.value_checks import MAX_LISTED
from tests.support.folders import HEADER, make_folder, rows_text


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))


def good_folder(root: Path, **changes: str) -> Path:
    """Three good episodes a, b, c; ``changes`` replaces the text of some data files."""
    files = {f"{i}.csv": HEADER + "\n" + rows_text() for i in "abc"}
    files.update({f"{k}.csv": v for k, v in changes.items()})
    return make_folder(root, "id,outcome\na,mounted\nb,not_mounted\nc,jammed\n", files)


def load_error(root: Path) -> DataError:
    with pytest.raises(DataError) as info:
        load_dataset(root, cache=False)
    return info.value


# --------------------------------------------------------------------------- tolerance


def test_public_layout_variants_load(tmp_path):
    """Trailing commas, upper case, another column order, BOM, CRLF, blank lines, extra columns."""
    columns = list(COLUMNS[::-1]) + ["Extra"]
    a_rows = rows_text().splitlines()
    reordered = "\n".join(",".join(r.split(",")[::-1] + ["7"]) for r in a_rows)
    files = {
        "a.csv": ",".join(c.upper() for c in COLUMNS) + ",\n" + "".join(r + ",\n" for r in a_rows),
        "b.csv": ",".join(columns) + "\n" + reordered + "\n",
        "c.csv": "\ufeff" + (HEADER + "\n" + rows_text()).replace("\n", "\r\n"),
        "d.csv": HEADER + ",\n" + rows_text(2) + "\n\n" + rows_text(3, first=2),
    }
    meta = "Sample,Label,operator\na.csv,Mounted,ann\nB,NotMounted,\nc,not mounted,bob\nd,JAMMED,\n"
    make_folder(tmp_path, meta, files)  # id B matches b.csv, ignoring case
    ds = load_dataset(tmp_path, cache=False)
    assert ds.ids == ["a", "B", "c", "d"]
    assert [e.outcome for e in ds] == [
        Outcome.MOUNTED,
        Outcome.NOT_MOUNTED,
        Outcome.NOT_MOUNTED,
        Outcome.JAMMED,
    ]
    for episode in ds:
        np.testing.assert_allclose(episode.time, np.arange(5) * 0.012)
        np.testing.assert_allclose(episode.channel("x"), np.arange(5) + 0.1, rtol=1e-6)
        np.testing.assert_allclose(episode.channel("vrotz"), np.arange(5) + 1.8, rtol=1e-6)
        assert (
            episode.period == pytest.approx(0.012)
            and episode.source == "real"
            and episode.phases is None
        )
    assert ds[0].meta == {"operator": "ann"} and ds[1].meta == {}
    assert not ds.report.skipped and not ds.report.unlisted
    (note,) = ds.report.warnings  # b.csv's column beyond the layout's, named once
    assert "ignored: extra (1 file(s))" in note
    kept = load_dataset(tmp_path, cache=False, extra_columns="keep")
    np.testing.assert_array_equal(kept[1].meta["extra"]["extra"], np.full(5, 7.0))


@pytest.mark.parametrize(
    "id_name", ["id", "ID", "sample", "Sample_ID", "file", "filename", "File Name", "name"]
)
@pytest.mark.parametrize("label_name", ["label", "Outcome", "CLASS", "result", "status"])
def test_id_and_label_column_names(tmp_path, id_name, label_name):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text(
        f"{id_name},{label_name}\na.csv,mounted\nb,Not_Mounted\nc,jammed\n"
    )
    assert load_dataset(tmp_path, cache=False).labels.tolist() == [0, 1, 2]


@pytest.mark.parametrize(
    ("spelling", "outcome"),
    [("Mounted", "mounted"), ("MOUNTED", "mounted"), ("not mounted", "not_mounted"), ("not_mounted", "not_mounted"),
     ("NotMounted", "not_mounted"), ("Not-Mounted", "not_mounted"), ("Jammed", "jammed"), (" JAMMED ", "jammed")],
)  # fmt: skip
def test_label_spellings(tmp_path, spelling, outcome):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text(f"id,label\na,{spelling}\n")
    (tmp_path / "data/b.csv").unlink()
    (tmp_path / "data/c.csv").unlink()
    assert load_dataset(tmp_path, cache=False)[0].outcome.value == outcome


def test_unlisted_file_is_reported_and_not_used(tmp_path):
    good_folder(tmp_path, z=HEADER + "\n" + rows_text())
    with pytest.warns(UserWarning, match="z.csv"):
        ds = load_dataset(tmp_path, cache=False)
    assert ds.ids == ["a", "b", "c"]
    assert ds.report.unlisted == ["z.csv"]


def test_irregular_sampling_is_a_warning(tmp_path):
    text = HEADER + "\n" + rows_text(5) + rows_text(3, first=5, t0=1.0)
    ds = load_dataset(good_folder(tmp_path, a=text), cache=False)
    assert ds[0].period == pytest.approx(0.012)
    assert len(ds.report.warnings) == 1 and "irregular sampling" in ds.report.warnings[0]
    assert "a.csv, line 7, column 'time'" in ds.report.warnings[0]


def test_decimal_time_stamps_give_one_period_whatever_the_length(tmp_path):
    # 0.012, 0.024...: the steps' float noise grows with the time, so the raw median step
    # of a 5000-row file is not a 1234-row file's; recordings of one clock get one period
    def text(n: int) -> str:
        rows = [f"{i * 0.012:.3f}," + ",".join(["0.5"] * 18) for i in range(n)]
        return HEADER + "\n" + "\n".join(rows) + "\n"

    raw = {
        n: float(np.median(np.diff([float(f"{i * 0.012:.3f}") for i in range(n)])))
        for n in (5000, 1234)
    }
    assert raw[5000] != raw[1234]  # the noise this guards against
    ds = load_dataset(good_folder(tmp_path, a=text(5000), b=text(1234)), cache=False)
    assert ds[0].period == ds[1].period == 0.012


# --------------------------------------------------------------------------- every bad input


def test_missing_folder(tmp_path):
    error = load_error(tmp_path / "nope")
    assert error.path == tmp_path / "nope" and "no such folder" in str(error)


def test_a_file_given_as_the_folder_is_named_a_file(tmp_path):
    (tmp_path / "meta.csv").write_text("id,outcome\n")
    error = load_error(tmp_path / "meta.csv")
    assert error.path == tmp_path / "meta.csv" and "a file, not a folder" in str(error)


def test_no_meta_csv(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").unlink()
    error = load_error(tmp_path)
    assert error.path == tmp_path and "no meta.csv" in str(error)
    assert "lies below" not in str(error)


def test_no_meta_csv_names_the_dataset_folder_below(tmp_path):
    # the public zip unpacked into a folder of its own: the error names where the data is
    good_folder(tmp_path / "unzipped" / "collars")
    error = load_error(tmp_path / "unzipped")
    assert error.path == tmp_path / "unzipped"
    assert f"a dataset folder lies below it: {tmp_path / 'unzipped' / 'collars'}" in str(error)


def test_no_data_folder(tmp_path):
    (tmp_path / "meta.csv").write_text("id,outcome\na,mounted\n")
    error = load_error(tmp_path)
    assert error.path == tmp_path and "no data/ folder" in str(error)


def test_listed_file_missing(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "data/b.csv").unlink()
    error = load_error(tmp_path)
    assert error.path == tmp_path / "data/b.csv"
    assert (
        "episode 'b' is listed on line 3 of meta.csv but its data file data/b.csv does not exist"
        in str(error)
    )


def test_duplicate_ids(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("id,outcome\na,mounted\nb,jammed\na,jammed\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row, error.column) == ("meta.csv", 2, "id")
    assert "duplicate id 'a': listed on lines 2, 4" in str(error)


def test_unknown_label(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("id,outcome\na,mounted\nb,broken\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row, error.column) == ("meta.csv", 3, "outcome")
    assert "unknown label 'broken': expected mounted, not_mounted or jammed" in str(error)


def test_missing_required_column(tmp_path):
    text = (
        HEADER.replace(",fy", "")
        + "\n"
        + "".join(
            ",".join(r.split(",")[:8] + r.split(",")[9:]) + "\n" for r in rows_text().splitlines()
        )
    )
    error = load_error(good_folder(tmp_path, b=text))
    assert (error.path.name, error.row, error.column) == ("b.csv", 1, "fy")
    assert "missing required column fy: expected the columns time,x," in str(error)


def test_non_numeric_cell(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[3] = lines[3].replace(",3,", ",abc,")  # column mx of the row on line 4
    error = load_error(good_folder(tmp_path, c="\n".join(lines) + "\n"))
    assert (error.path.name, error.row, error.column) == ("c.csv", 4, "mx")
    assert "'abc' is not a number: expected a number" in str(error)


def test_empty_cell(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[2] = lines[2].replace(",2.3,", ",,")
    error = load_error(good_folder(tmp_path, a="\n".join(lines) + "\n"))
    assert (error.row, error.column) == (3, "vx") and "an empty cell: expected a number" in str(
        error
    )


@pytest.mark.parametrize(
    ("cell", "word"),
    [("nan", "NaN"), ("NaN", "NaN"), ("inf", "infinity"), ("-Infinity", "infinity")],
)
def test_nan_or_infinity(tmp_path, cell, word):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[5] = lines[5].replace(",4.3,", f",{cell},")
    error = load_error(good_folder(tmp_path, b="\n".join(lines) + "\n"))
    assert (error.path.name, error.row, error.column) == ("b.csv", 6, "z")
    assert f"{word} is not allowed: expected a finite number" in str(error)


def test_a_value_beyond_float32_names_its_row_and_channel(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[5] = lines[5].replace(",4.3,", ",-1e39,")
    error = load_error(good_folder(tmp_path, b="\n".join(lines) + "\n"))
    assert (error.path.name, error.row, error.column) == ("b.csv", 6, "z")
    assert "-1e+39 does not fit a float32" in str(error)


def test_time_not_increasing(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[4] = "0.012" + lines[4][lines[4].index(",") :]  # line 5 repeats line 3's time
    error = load_error(good_folder(tmp_path, a="\n".join(lines) + "\n"))
    assert (error.path.name, error.row, error.column) == ("a.csv", 5, "time")
    assert "time 0.012 does not increase from 0.024 on line 4" in str(error)


def test_header_only_file(tmp_path):
    error = load_error(good_folder(tmp_path, c=HEADER + "\n"))
    assert (error.path.name, error.row) == ("c.csv", 1) and "header but no data rows" in str(error)


def test_empty_file(tmp_path):
    error = load_error(good_folder(tmp_path, c=""))
    assert error.path.name == "c.csv" and "the file is empty: expected the header time,x," in str(
        error
    )


def test_data_file_in_another_delimiter(tmp_path):
    text = (HEADER + "\n" + rows_text()).replace(",", ";")
    error = load_error(good_folder(tmp_path, b=text))
    assert (error.path.name, error.row) == ("b.csv", 1)
    assert "fields are separated by semicolons (';'): expected commas (',')" in str(error)


def test_row_with_a_wrong_field_count(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[2] += ",99"
    error = load_error(good_folder(tmp_path, a="\n".join(lines) + "\n"))
    assert (error.path.name, error.row) == (
        "a.csv",
        3,
    ) and "the row has 20 fields: the header has 19" in str(error)


def test_not_utf8(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "data/a.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    error = load_error(tmp_path)
    assert error.path.name == "a.csv" and "not a UTF-8 text file" in str(error)


def test_meta_in_another_delimiter(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("id\toutcome\na\tmounted\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row) == ("meta.csv", 1) and "separated by tabs" in str(error)


def test_meta_without_id_column(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("what,outcome\na,mounted\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row) == ("meta.csv", 1)
    assert "no recognisable id column: expected one named id, sample_id" in str(error)
    assert "found what, outcome" in str(error)


def test_meta_without_label_column(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("id,comment\na,fine\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row) == (
        "meta.csv",
        1,
    ) and "no recognisable label column" in str(error)


@pytest.mark.parametrize(
    ("text", "message"), [("", "meta.csv is empty"), ("id,outcome\n", "lists no episodes")]
)
def test_empty_or_header_only_meta(tmp_path, text, message):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text(text)
    assert message in str(load_error(tmp_path))


def test_bad_project_fields_in_meta(tmp_path):
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text(
        'id,outcome,first_contact,meta\na,mounted,soon,\nb,jammed,,"[1, 2]"\n'
    )
    with pytest.raises(DataError) as info:
        load_dataset(tmp_path, cache=False)
    assert (info.value.row, info.value.column) == (2, "first_contact")
    assert "'soon' is not a finite number of seconds" in str(info.value)
    (tmp_path / "data/c.csv").unlink()
    with pytest.warns(UserWarning, match="skipped 2"):
        ds = load_dataset(tmp_path, on_error="skip", cache=False)
    assert "not a JSON object" in dict(ds.report.skipped)["b"]


def test_the_extra_key_is_reserved_in_meta(tmp_path):
    # episode.meta["extra"] holds the data files' extra columns: a free column or a JSON key
    # of that name would be taken for them (and broke the cache)
    good_folder(tmp_path)
    (tmp_path / "meta.csv").write_text("id,outcome,extra\na,mounted,re-run\nb,not_mounted,\n")
    error = load_error(tmp_path)
    assert (error.row, error.column) == (2, "extra")
    assert "reserved for the data files' extra columns" in str(error)
    (tmp_path / "meta.csv").write_text('id,outcome,meta\na,mounted,"{""extra"": 5}"\n')
    error = load_error(tmp_path)
    assert (error.row, error.column) == (2, "meta")
    assert "holds the key 'extra'" in str(error)
    (tmp_path / "meta.csv").write_text("id,outcome,Extra\na,mounted,re-run\nb,jammed,\nc,jammed,\n")
    assert load_dataset(tmp_path)[0].meta == {"Extra": "re-run"}  # another name, cached too


@pytest.mark.parametrize(
    ("header", "message", "column"),
    [
        (",id,outcome", "column 1 of the header has no name", None),
        ("id,outcome,,note", "column 3 of the header has no name", None),
        ("id,outcome,note,note", "names column 'note' 2 times", "note"),
    ],
)
def test_meta_columns_need_one_name_each(tmp_path, header, message, column):
    # a pandas index column went into meta[""]; a repeated name kept its last cell only
    good_folder(tmp_path)
    cells = {"id": "a", "outcome": "mounted", "note": "x", "": "0"}
    row = ",".join(cells[name] for name in header.split(","))
    (tmp_path / "meta.csv").write_text(f"{header}\n{row}\n")
    error = load_error(tmp_path)
    assert (error.path.name, error.row, error.column) == ("meta.csv", 1, column)
    assert message in str(error)


# --------------------------------------------------------------------------- skip mode


def test_skip_mode_lists_every_skipped_episode(tmp_path):
    nan_text = (HEADER + "\n" + rows_text()).replace(",2.5,", ",nan,")
    good_folder(tmp_path, b=nan_text, c="")
    meta = "id,outcome\na,mounted\nb,jammed\nc,mounted\nd,mounted\ne,exploded\n"
    (tmp_path / "meta.csv").write_text(meta)
    (tmp_path / "data/e.csv").write_text(HEADER + "\n" + rows_text())
    with pytest.warns(UserWarning, match="skipped 4 bad episode"):
        ds = load_dataset(tmp_path, on_error="skip", cache=False)
    assert ds.ids == ["a"]
    reasons = dict(ds.report.skipped)
    assert list(reasons) == ["b", "c", "d", "e"]
    assert "b.csv, line 3, column 'vz': NaN is not allowed" in reasons["b"]
    assert "the file is empty" in reasons["c"]
    assert "data/d.csv does not exist" in reasons["d"]
    assert "unknown label 'exploded'" in reasons["e"]
    with pytest.raises(DataError, match="NaN is not allowed"):  # strict stops at the first bad one
        load_dataset(tmp_path, cache=False)


def test_many_bad_cells_are_counted(tmp_path):
    rows = [line.split(",") for line in rows_text(30).splitlines()]
    text = HEADER + "\n" + "".join(",".join(r[:1] + ["q"] + r[2:]) + "\n" for r in rows)
    (tmp_path / "f.csv").write_text(text)
    errors = read_episode_file(tmp_path / "f.csv").errors
    assert [e.row for e in errors[:-1]] == list(range(2, 2 + MAX_LISTED))
    assert all(e.column == "x" and "'q' is not a number" in e.reason for e in errors[:-1])
    assert errors[-1].reason == f"{30 - MAX_LISTED} more non-numeric cells not listed"
