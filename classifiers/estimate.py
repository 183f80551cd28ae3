"""How long a study run will take, from one timed fold of each model on the data at hand.

:func:`estimate_run` trains, for each model of the grid, the configuration its studies
draw first (slot 0, the model's default configuration: :mod:`classifiers.slots`) on the
first cross-validation fold, with
the first treatment and input set of the grid and the torch threads a worker would get,
and extrapolates:

- a fold of another treatment costs the pre-processing plus the timed training scaled by
  the training rows that treatment gives (SMOTE to the majority count, ``synthetic`` four
  times that) over those of the timed one;
- a study costs trials x folds such folds, plus one retraining on the whole training part
  (k / (k - 1) of a fold's rows) that runs once, after the searches;
- ``w`` workers on each of ``m`` machines of ``c`` cores run the searches
  ``min(w, c) * m`` times as fast (a worker is assumed as fast as the timed one, whatever
  its thread count), the retraining not at all.

It is an upper estimate where the pruner stops trials early (the timed fold runs to its
end) and a rough one everywhere: configurations differ in size by orders of magnitude
and the default one, smaller than most of Table 1's, stands for all of a model's; other
input sets differ in channels only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import optuna

from classifiers.cv import RunSpec, train_and_score
from classifiers.models import default_params, search_space
from classifiers.placement import available_cores, threads_per_worker, torch_threads
from classifiers.progress import format_seconds
from classifiers.report_tables import markdown_table
from classifiers.search import model_input_shape, over_budget
from classifiers.slots import slot_sampler
from classifiers.study import StudyConfig, prepare
from classifiers.treatments import apply_treatment
from collar_gym.data import Dataset

#: Draws tried per model for a configuration within the parameter budget.
MAX_DRAWS = 50


@dataclass(frozen=True)
class FoldTiming:
    """One timed fold.

    :param model: the model.
    :param params: the configuration trained.
    :param n_params: its trainable parameters.
    :param seconds: wall time of the fold (pre-processing, training, scoring).
    :param train_seconds: of which training.
    :param epochs: epochs trained (early stopping may stop before the most).
    """

    model: str
    params: dict
    n_params: int
    seconds: float
    train_seconds: float
    epochs: int


@dataclass(frozen=True)
class Estimate:
    """What a run costs, in seconds of one worker, and its wall time on many.

    :param timings: the timed fold of each model.
    :param rows: training rows each treatment gives, over those of the timed treatment.
    :param search_seconds: every study's trials x folds, one worker.
    :param retrain_seconds: the retraining of every study, once.
    :param threads: torch threads of the timed folds.
    :param cores: cores of this machine (assumed of every machine).
    """

    timings: tuple[FoldTiming, ...]
    rows: dict[str, float]
    search_seconds: float
    retrain_seconds: float
    threads: int
    cores: int

    def wall(self, workers: int, machines: int = 1) -> float:
        """Expected wall time with ``workers`` per machine on ``machines`` machines."""
        return self.search_seconds / (min(workers, self.cores) * machines) + self.retrain_seconds

    def table(self, max_workers: int, machines: int) -> str:
        """Wall times, one row per worker count 1..``max_workers``, a column per machine count."""
        counts = range(1, machines + 1)
        header = ["workers per machine"] + [f"{m} machine{'s' if m > 1 else ''}" for m in counts]
        rows = (
            [str(w)] + [format_seconds(self.wall(w, m)) for m in counts]
            for w in range(1, max_workers + 1)
        )
        return markdown_table(header, rows)


def _first_draw(model: str, config: StudyConfig, channels: tuple[str, ...]) -> dict:
    """The configuration a study of ``model`` draws first, within the parameter budget."""
    shape = model_input_shape(config.inputs[0], config.preprocessing, channels)
    for attempt in range(MAX_DRAWS):
        sampler = slot_sampler(config.seed, 0, attempt, default_params(model))
        study = optuna.create_study(sampler=sampler)
        params = search_space(model, study.ask())
        if over_budget(model, params, shape, config.max_params) is None:
            return params
    raise ValueError(
        f"no {model} configuration within {config.max_params} parameters in {MAX_DRAWS} draws"
    )


def time_folds(
    dataset: Dataset,
    config: StudyConfig,
    threads: int,
    device: str = "auto",
    say: Callable[[str], None] | None = print,
) -> tuple[tuple[FoldTiming, ...], dict[str, float], float]:
    """Time the first fold of each model (see the module).

    :return: the timings, the treatments' row ratios, and the pre-processing seconds of a fold.
    """
    train = dataset.train_test_split()[0]
    fit_idx, val_idx = next(train.kfold(config.folds))
    fit, val = train.subset(fit_idx), train.subset(val_idx)
    timed = config.treatments[0]
    spec0 = RunSpec(
        config.models[0],
        timed,
        config.inputs[0],
        {},
        config.epochs,
        config.preprocessing,
        config.seed,
    )
    start = time.perf_counter()
    pipeline = spec0.pipeline()
    x, y = pipeline.fit_select(fit)
    pipeline.transform(val)
    prep = time.perf_counter() - start
    n_rows = {t: len(apply_treatment(t, x, y, config.seed)[1]) for t in config.treatments}
    rows = {t: n / n_rows[timed] for t, n in n_rows.items()}
    timings = []
    with torch_threads(threads):
        # torch's first training in a process pays for its set-up: not part of a fold
        train_and_score(
            fit,
            val,
            RunSpec("cnn", timed, config.inputs[0], {}, 1, config.preprocessing, device=device),
        )
        for model in config.models:
            params = _first_draw(model, config, fit.channels)
            spec = RunSpec(
                model,
                timed,
                config.inputs[0],
                params,
                config.epochs,
                config.preprocessing,
                config.seed,
                device,
            )
            start = time.perf_counter()
            scored = train_and_score(fit, val, spec)
            t = FoldTiming(
                model, params, scored.estimator.n_params_, time.perf_counter() - start,
                scored.train_seconds, len(scored.estimator.history_),
            )  # fmt: skip
            timings.append(t)
            if say:
                say(
                    f"[estimate] {model}: one fold of {len(fit)} episodes in {t.seconds:.1f}s "
                    f"({t.epochs} epochs, {t.n_params} parameters, {threads} threads)"
                )
    return tuple(timings), rows, prep


def estimate_run(
    dataset: Dataset,
    config: StudyConfig,
    max_workers: int | None = None,
    machines: int = 4,
    device: str = "auto",
    say: Callable[[str], None] | None = print,
) -> Estimate:
    """Time one fold of each model and print the run's expected wall time (see the module).

    :param dataset: all episodes (the study's 80/20 split is taken).
    :param config: the run.
    :param max_workers: the most workers per machine to show; None or 1 (the study
        command's default ``--workers``) shows up to the cores. The folds are timed with the
        threads each of that many workers gets.
    :param machines: the most machines to show.
    :param device: where the folds train.
    :param say: called with each line (None: silent).
    """
    config = prepare(dataset, config, say)[0]
    cores = available_cores()
    max_workers = max_workers if max_workers and max_workers > 1 else cores
    threads = threads_per_worker(max_workers, cores)
    timings, rows, prep = time_folds(dataset, config, threads, device, say)
    by_model = {t.model: t for t in timings}
    k = config.folds
    search_s = retrain_s = 0.0
    for model, treatment, _inputs in config.grid:
        t = by_model[model]
        fold = prep + (t.seconds - prep) * rows[treatment]
        search_s += config.trials * k * fold
        retrain_s += prep + (t.seconds - prep) * rows[treatment] * k / (k - 1)
    est = Estimate(timings, rows, search_s, retrain_s, threads, cores)
    if say:
        fits = len(config.grid) * config.trials * k
        say(
            f"[estimate] {len(config.grid)} studies x {config.trials} trials x {k} folds = {fits} fits; "
            f"one worker: searches {format_seconds(search_s)}, retraining {format_seconds(retrain_s)}; "
            f"treatment rows vs {config.treatments[0]}: "
            + ", ".join(f"{t} {r:.2f}x" for t, r in rows.items())
        )
        say(
            f"expected wall time ({cores} cores per machine, folds timed with {threads} torch threads; "
            "an upper estimate where the pruner stops trials early):"
        )
        say(est.table(max_workers, machines))
    return est
