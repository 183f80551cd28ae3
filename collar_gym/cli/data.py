"""``collar-screw data``: the command group that summarises, checks and plots a dataset folder.

:data:`data_app` holds ``describe`` and ``validate`` (here) and ``plot``
(:mod:`collar_gym.cli.plot`); the root app adds the group (:mod:`agents.cli`).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from collar_gym.cli.console import console
from collar_gym.cli.options import DataOption, DatasetArgument, chosen_folder
from collar_gym.cli.plot import plot
from collar_gym.data import CLASSES, load_dataset, validate_dataset


def describe(
    path: DatasetArgument = None,
    data: DataOption = None,
    no_cache: Annotated[
        bool, typer.Option("--no-cache", help="Parse the CSV files even when cached.")
    ] = False,
) -> None:
    """Class counts, episode lengths, channels and sample period of a dataset (exit code 1
    when every episode was skipped as bad)."""
    from collar_gym.sources import dataset_folder

    path = dataset_folder(chosen_folder(path, data))
    with warnings.catch_warnings():  # this command prints the load report itself, below
        warnings.simplefilter("ignore", UserWarning)
        dataset = load_dataset(path, on_error="skip", cache=not no_cache)
    counts = dataset.class_counts()
    total = len(dataset)
    classes = Table(title=f"{path}: {total} episodes")
    classes.add_column("outcome")
    classes.add_column("episodes", justify="right")
    classes.add_column("share", justify="right")
    for name in CLASSES:
        classes.add_row(name, str(counts[name]), f"{counts[name] / total:.1%}" if total else "-")
    console.print(classes)
    if total:
        lengths = np.array([len(e) for e in dataset])
        durations = np.array([e.duration for e in dataset])
        periods = np.array([e.period for e in dataset])
        sources = {
            s: sum(e.source == s for e in dataset) for s in sorted({e.source for e in dataset})
        }
        summary = Table(show_header=False)
        summary.add_column("property", style="bold")
        summary.add_column("value")
        summary.add_row("length (rows)", _min_median_max(lengths, "{:.0f}"))
        summary.add_row("duration (s)", _min_median_max(durations, "{:.2f}"))
        summary.add_row("sample period (ms)", _min_median_max(periods * 1e3, "{:.3f}"))
        summary.add_row("channels", f"{len(dataset.channels)}: {', '.join(dataset.channels)}")
        summary.add_row("sources", ", ".join(f"{s} {n}" for s, n in sources.items()))
        console.print(summary)
    report = dataset.report
    if report is not None and report.skipped:
        console.print(
            f"[yellow]skipped {len(report.skipped)} bad episode(s):[/] "
            f"{', '.join(i for i, _ in report.skipped)}; `collar-screw data validate {path}` lists every problem",
            soft_wrap=True, highlight=False,
        )  # fmt: skip
    if report is not None and report.unlisted:
        console.print(
            f"[yellow]not listed in meta.csv, not loaded:[/] {', '.join(report.unlisted)}",
            soft_wrap=True,
        )
    for warning in report.warnings if report is not None else ():
        console.print(f"[yellow]warning:[/] {warning}", soft_wrap=True, highlight=False)
    if not total:  # every listed episode was skipped: nothing was described
        raise typer.Exit(1)


def _min_median_max(values: np.ndarray, fmt: str) -> str:
    return (
        " / ".join(fmt.format(v) for v in (values.min(), np.median(values), values.max()))
        + "  (min / median / max)"
    )


def validate(
    path: DatasetArgument = None,
    data: DataOption = None,
    cache: Annotated[
        bool,
        typer.Option(
            "--cache",
            help="Also check the folder's binary cache entries, every episode's checksum included.",
        ),
    ] = False,
) -> None:
    """Check every episode and list every problem; exit code 0 when there are no errors."""
    from collar_gym.sources import dataset_folder

    path = dataset_folder(chosen_folder(path, data))
    problems = validate_dataset(path)
    errors = [p for p in problems if p.severity == "error"]
    for p in problems:
        style = "red" if p.severity == "error" else "yellow"
        console.print(f"[{style}]{p.severity}[/] {p}", soft_wrap=True, highlight=False, markup=True)
    n_warn = len(problems) - len(errors)
    if cache:
        errors += _check_cache(path)
    if errors:
        console.print(
            f"[bold red]{path}: {len(errors)} error(s), {n_warn} warning(s)[/]",
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(1)
    console.print(
        f"[bold green]{path}: valid[/] ({n_warn} warning(s))", highlight=False, soft_wrap=True
    )


def _check_cache(path: Path) -> list[str]:
    """Print the state of every cache entry of the folder's current content (each load
    option: ``on_error`` strict or skip, extra columns ignored or kept, either cache key):
    every checksum, and its episodes against the CSV files parsed anew; the errors found."""
    import itertools
    import warnings

    from collar_gym.data import DataError
    from collar_gym.data.cache import BrokenEntry, DatasetCache
    from collar_gym.data.loader import parse_dataset

    parsed: dict[tuple[str, str], object] = {}

    def differs(store: DatasetCache, on_error: str, extra: str) -> str | None:
        if (on_error, extra) not in parsed:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the problems are listed above
                    parsed[on_error, extra] = parse_dataset(path, on_error, extra)
            except DataError as error:
                parsed[on_error, extra] = error
        fresh = parsed[on_error, extra]
        if isinstance(fresh, DataError):
            return f"the CSV files no longer load in this mode ({fresh})"
        try:
            return store.differs_from(fresh)
        except BrokenEntry as error:
            return str(error)

    errors, found = [], 0
    options = itertools.product(("raise", "skip"), ("ignore", "keep"), ("stat", "content"))
    for on_error, extra, key in options:
        store = DatasetCache(path, {"on_error": on_error, "extra_columns": extra}, key)
        if store.folder is None or not store.folder.is_dir():
            continue
        found += 1
        which = f"on_error={on_error}, extra_columns={extra}, cache_key={key}"
        reason = store.verify()
        stale = differs(store, on_error, extra) if reason is None else None
        if stale is not None:
            console.print(
                f"[red]error[/] cache entry ({which}): stale, {stale}: a load still serves it "
                "(its key sees the same sizes and modification times); delete "
                f"{store.folder} or load with cache_key='content'",
                highlight=False, soft_wrap=True,
            )  # fmt: skip
            errors.append(f"stale cache entry {store.folder}")
        elif reason is None:
            console.print(
                f"cache entry ({which}): valid, every checksum matches ({store.folder})",
                highlight=False, soft_wrap=True,
            )  # fmt: skip
        else:
            console.print(
                f"[red]error[/] cache entry ({which}): {reason}; the next load rebuilds it from "
                "the CSV files",
                highlight=False, soft_wrap=True,
            )  # fmt: skip
            errors.append(reason)
    if not found:
        console.print(
            f"cache entry: none for the current content of {path} (nothing to check)",
            highlight=False, soft_wrap=True,
        )  # fmt: skip
    return errors


data_app = typer.Typer(
    help="Inspect, validate and plot datasets in the public layout.", no_args_is_help=True
)
data_app.command("describe")(describe)
data_app.command("validate")(validate)
data_app.command("plot")(plot)
