"""``collar-screw study``: the paper's study, from one command."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from collar_gym.cli.app import app, console


@app.command("study")
def study_command(
    profile: Annotated[
        str, typer.Option(help="quick (minutes on 2 CPU cores) or paper (the full grid).")
    ] = "quick",
    models: Annotated[
        str | None,
        typer.Option(help="Comma-separated: mlp,cnn,lstm,transformer,vit. Default: the profile's."),
    ] = None,
    treatments: Annotated[
        str | None, typer.Option(help="Comma-separated: original,cw,balanced,synthetic.")
    ] = None,
    inputs: Annotated[
        str | None, typer.Option(help="Comma-separated input sets: ft,ft+rot.")
    ] = None,
    trials: Annotated[
        int | None,
        typer.Option(min=1, help="Finished trials per study (a rerun only adds the missing ones)."),
    ] = None,
    folds: Annotated[
        int | None, typer.Option(min=2, help="Cross-validation folds per trial.")
    ] = None,
    epochs: Annotated[
        int | None,
        typer.Option(min=1, help="Most training epochs (early stopping may stop sooner)."),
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
    data: Annotated[
        Path | None,
        typer.Option(
            help="Dataset folder in the public layout. Default: the embedded simulated data."
        ),
    ] = None,
    storage: Annotated[
        str | None,
        typer.Option(
            help="Optuna storage: sqlite:///FILE, postgresql://..., mysql://... or journal:PATH. Default: OUT/optuna.db."
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option(help="Output folder: report.md, results.json, PNGs, models/.")
    ] = Path("study"),
    objective: Annotated[
        str | None,
        typer.Option(help="mounted_precision (the paper's, maximised) or task_cost (minimised)."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the samplers, treatments and estimators.")
    ] = None,
    max_params: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Parameter budget: larger sampled configurations are redrawn untrained; 0: none.",
        ),
    ] = None,
) -> None:
    """Search, cross-validate, retrain and report the paper's models on one dataset.

    Explicit options override the profile. Rerunning the same command on the same
    storage resumes the studies: finished trials are kept and only missing ones run.
    """
    import optuna

    from classifiers.study import parse_list, profile_config, run_study
    from collar_gym.sources import resolve_dataset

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
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # our own line per trial instead
    dataset = resolve_dataset(data)
    source = str(data) if data is not None else "the embedded default (simulated) dataset"
    n_runs = len(config.grid)
    console.print(
        f"study ({profile}): {n_runs} runs x {config.trials} trials x {config.folds} folds on {len(dataset)} "
        f"episodes from {source}; objective {config.objective}; output {out}",
        highlight=False,
    )
    run_study(
        dataset,
        config,
        out,
        storage,
        progress=lambda line: console.print(line, highlight=False, markup=False, soft_wrap=True),
        meta={"profile": profile, "data": source},
    )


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
