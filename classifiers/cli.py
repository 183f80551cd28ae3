"""``collar-screw study``: the paper's study, from one command.

:func:`study_command` is the command; the root app adds it (:mod:`agents.cli`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from collar_gym.cli.console import console, print_error
from collar_gym.cli.options import (
    DataOption,
    check_folder_can_be_made,
    epochs_option,
    out_option,
    seed_option,
)


def study_command(
    profile: Annotated[
        str, typer.Option(help="quick (minutes on 2 CPU cores) or paper (the full grid).")
    ] = "quick",
    models: Annotated[
        str | None,
        typer.Option(help="Comma-separated: mlp,cnn,lstm,transformer,vit. Default: all five."),
    ] = None,
    treatments: Annotated[
        str | None,
        typer.Option(
            help="Comma-separated: original,cw,balanced,synthetic. Default: the profile's "
            "(quick original,balanced; paper all four)."
        ),
    ] = None,
    inputs: Annotated[
        str | None,
        typer.Option(
            help="Comma-separated input sets: ft, ft+rot or all. Default: the profile's "
            "(quick ft; paper ft,ft+rot)."
        ),
    ] = None,
    trials: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Finished trials per study (a rerun only adds the missing ones). Default: the "
            "profile's (quick 3, paper 100).",
        ),
    ] = None,
    folds: Annotated[
        int | None,
        typer.Option(
            min=2,
            help="Cross-validation folds per trial. Default: the profile's (quick 3, paper 10).",
        ),
    ] = None,
    epochs: Annotated[
        int | None, epochs_option("the profile's (quick 10, paper the estimator's 100)")
    ] = None,
    sync: Annotated[
        bool | None,
        typer.Option(
            "--sync/--no-sync",
            help="Synchronise episodes at the detected first contact. Default: on (the paper's); "
            "recordings that start in contact need --no-sync.",
            show_default=False,
        ),
    ] = None,
    length: Annotated[
        str | None,
        typer.Option(
            metavar="N|auto",
            help="Samples per episode after synchronisation; auto: the shortest training episode. "
            "Default: 5000 (the paper's), or auto when the median training episode is under half of it.",
        ),
    ] = None,
    segments: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="PAA segments of the pre-processed series. Default: the profile's (paper 200, "
            "quick 50), at most the length.",
        ),
    ] = None,
    clean: Annotated[
        bool | None,
        typer.Option(
            "--clean/--no-clean",
            help="Remove outlier training episodes before fitting. Default: on (the paper's).",
            show_default=False,
        ),
    ] = None,
    data: DataOption = None,
    storage: Annotated[
        str | None,
        typer.Option(
            help="Optuna storage: sqlite:///FILE, postgresql://..., mysql://... or journal:PATH. Default: OUT/optuna.db."
        ),
    ] = None,
    out: Annotated[
        Path, out_option("Output folder: report.md, results.json, PNGs, models/.")
    ] = Path("study"),
    objective: Annotated[
        str | None,
        typer.Option(
            help="mounted_precision (the paper's, maximised) or task_cost (minimised). "
            "Default: mounted_precision."
        ),
    ] = None,
    seed: Annotated[
        int | None, seed_option("Seed of the samplers, treatments and estimators. Default: 0.")
    ] = None,
    max_params: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Parameter budget: larger sampled configurations are redrawn untrained; 0: none. "
            "Default: the profile's (quick 100000, paper none).",
        ),
    ] = None,
    workers: Annotated[
        int,
        typer.Option(
            min=1,
            help="Search worker processes on this machine (each gets cores/N torch threads); "
            "N > 1 needs --storage journal:PATH or postgresql://...",
        ),
    ] = 1,
    device: Annotated[
        str,
        typer.Option(help="auto, cpu, cuda (one visible GPU per worker, round-robin) or cuda:N."),
    ] = "auto",
    search_only: Annotated[
        bool,
        typer.Option(
            "--search-only", help="Run the searches only; another run collects the report."
        ),
    ] = False,
    report_only: Annotated[
        bool,
        typer.Option(
            "--report-only",
            help="No search: retrain and report once every study in the storage holds its trials.",
        ),
    ] = False,
    heartbeat: Annotated[
        int,
        typer.Option(
            min=1,
            help="Seconds between heartbeats on database storages (not SQLite); a trial silent for 3x as long is "
            "failed and retried.",
        ),
    ] = 60,
    estimate: Annotated[
        bool,
        typer.Option(
            "--estimate",
            help="Time one fold of each model on this data, print the expected wall time of "
            "the run for 1..N workers and machines, and stop.",
        ),
    ] = False,
    machines: Annotated[
        int, typer.Option(min=1, help="With --estimate: machines to show (1..M).")
    ] = 4,
) -> None:
    """Search, cross-validate, retrain and report the paper's models on one dataset.

    Explicit options override the profile. Rerunning the same command on the same
    storage resumes the studies: finished trials are kept and only missing ones run. The
    same command on several machines against one PostgreSQL database shares the work
    (README: "Many workers, many machines").
    """
    options = dict(locals())
    # imported here: they import torch and Optuna, which other commands need not wait for
    from classifiers.storage import shown_url
    from classifiers.workers import WorkersFailed

    try:
        _study(**options)
    except KeyboardInterrupt:  # Ctrl-C: one line, not Optuna's and torch's tracebacks
        shown = shown_url(storage) if storage else f"sqlite:///{out / 'optuna.db'}"
        print_error(
            f"interrupted: the finished trials are kept in {shown} and the running ones were "
            "failed; rerun the same command to resume (they run again, the rest are kept)",
            prefix="",
        )
        raise typer.Exit(130) from None
    except ValueError as err:
        print_error(str(err))
        raise typer.Exit(2) from None
    except WorkersFailed as err:
        print_error(str(err))
        raise typer.Exit(1) from None


def _check_out(out: Path, storage: str | None) -> None:
    """Refuse an ``--out`` that cannot become a writable folder, or that holds files of
    something other than a study (another command's run, files of your own), touching nothing.

    :param out: the study's output folder.
    :param storage: the ``--storage`` given (None: ``OUT/optuna.db``).
    :raises FileExistsError: naming ``--out`` and what stands in the way or what it holds.
    """
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file: expected a folder for the study")
    check_folder_can_be_made(out)
    held = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if not held:
        return
    from classifiers.storage import DEFAULT_DB, storage_file

    # what a study writes into its folder before its report (the default storage, the
    # retrained models, or the --storage file kept there): a rerun resumes it; results.json
    # and report.md tell nothing, other commands write them too
    ours = {out / DEFAULT_DB, out / "models"}
    kept = None if storage is None else storage_file(storage)
    if kept:
        ours.add(Path(kept).expanduser())
    if not any(p.exists() and p.parent.resolve() == out.resolve() for p in ours):
        shown = ", ".join(held[:5]) + (f" and {len(held) - 5} more" if len(held) > 5 else "")
        raise FileExistsError(
            f"--out {out} is not empty ({shown}) and holds no study: its report.md and "
            "results.json would be written over; choose an empty or new folder, or the "
            "folder of the study to resume"
        )


def _study(
    profile: str, models: str | None, treatments: str | None, inputs: str | None,
    trials: int | None, folds: int | None, epochs: int | None, sync: bool | None,
    length: str | None, segments: int | None, clean: bool | None, data: Path | None,
    storage: str | None, out: Path, objective: str | None, seed: int | None,
    max_params: int | None, workers: int, device: str, search_only: bool, report_only: bool,
    heartbeat: int, estimate: bool, machines: int,
) -> None:  # fmt: skip
    """:func:`study_command`'s work, its options as they came.

    :raises ValueError: for a bad option, storage or data, in one line.
    """
    import optuna
    import torch

    from classifiers.placement import worker_device
    from classifiers.storage import Heartbeat, open_storage
    from classifiers.study import parse_list, profile_config, run_study
    from classifiers.workers import check_parallel_storage
    from collar_gym.sources import describe_source, resolve_dataset

    preprocessing = {
        k: v
        for k, v in {
            "sync": sync, "length": _length(length), "segments": segments, "clean": clean,
        }.items()
        if v is not None
    }  # fmt: skip
    config = profile_config(
        profile,
        models=parse_list(models),
        treatments=parse_list(treatments),
        inputs=parse_list(inputs),
        trials=trials,
        folds=folds,
        epochs=epochs,
        preprocessing=preprocessing or None,
        objective=objective,
        seed=seed,
        max_params=max_params or None,
    )
    if max_params == 0:  # an explicit 0 lifts the profile's budget
        config = replace(config, max_params=None)
    if search_only and report_only:
        raise typer.BadParameter("--search-only and --report-only exclude each other")
    if not estimate:  # refuse a storage or a device that cannot work before the data load
        _check_out(out, storage)
        check_parallel_storage(storage, workers)
        for i in range(workers):
            worker_device(device, i, torch.cuda.device_count())
        if storage is not None:
            open_storage(storage, out)
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # our own line per trial instead
    dataset = resolve_dataset(data)
    source = describe_source(data)
    n_runs = len(config.grid)
    console.print(
        f"study ({profile}): {n_runs} runs x {config.trials} trials x {config.folds} folds on {len(dataset)} "
        f"episodes from {source}; objective {config.objective}; output {out}",
        highlight=False,
    )
    say = lambda line: console.print(line, highlight=False, markup=False, soft_wrap=True)  # noqa: E731
    meta = {"profile": profile, "data": source}
    if estimate:
        from classifiers.estimate import estimate_run

        estimate_run(
            dataset, config, max_workers=workers, machines=machines, device=device, say=say
        )
        return
    run_study(
        dataset, config, out, storage, progress=say, meta=meta, workers=workers,
        device=device, heartbeat=Heartbeat(heartbeat, 3 * heartbeat),
        source="default" if data is None else str(data), search=not report_only,
        report=not search_only,
    )  # fmt: skip


def _length(value: str | None) -> int | str | None:
    """``--length``: a positive number of samples or ``auto``."""
    if value is None or value.strip().lower() == "auto":
        return None if value is None else "auto"
    try:
        number = int(value)
    except ValueError:
        number = 0
    if number < 1:
        raise typer.BadParameter(f"{value!r}: expected a positive number of samples or 'auto'")
    return number
