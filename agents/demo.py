"""``collar-screw demo``: the whole task on the embedded default data, in minutes.

1. the default dataset (simulated once, then read from the cache: :func:`collar_gym.sources.resolve_dataset`);
2. each classifier of :data:`DEMO_CANDIDATES` (trained with prefix augmentation so it can
   score streams) on the classifier part of the training split;
3. every policy fitted on the validation part (:mod:`agents.validation`) for each candidate;
   the candidate whose cost-aware policy has the least validation mean cost is kept;
4. a PPO agent on the classifier's belief, trained briefly on the validation episodes;
5. the pin level (``pin_level/``): the benchmark's protocol at its ``demo`` profile
   (:func:`agents.benchmark.run_benchmark`: the streaming ``ft+kin`` belief, its rules and one
   PPO agent, fitted on the training split, played on the same test split and fresh set as
   the rest), since under the single-attempt costs aborting everything looks cheap;
6. every policy evaluated on the test split and on a freshly simulated set (a seed the
   default dataset does not use), with ``report.md``, ``results.json`` and figures, each
   written once by :func:`agents.experiment.evaluate` (the demo hands it its candidates and
   the pin level's tables, which the report puts before the single-attempt ones).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from agents import rl
from agents.benchmark import FRESH_EPISODES, FRESH_SEED, PROFILES, run_benchmark
from agents.common.run_folder import start_run
from agents.experiment import evaluate, scorer_factory
from agents.report_benchmark import is_early, table
from agents.validation import STRIDE, WINDOW, FittedPolicies, fit_policies, split_validation
from classifiers.artifacts import Artifact, train_artifact
from classifiers.estimator import TimeSeriesClassifier
from classifiers.numerics import caveat, compatible_mkl, numerics
from collar_gym.costs import DEFAULT_LINE_COSTS
from collar_gym.data import Dataset
from collar_gym.preprocessing import Pipeline

#: The demo's classifier candidates, each trained on the classifier part and scored on
#: validation; the one whose cost-aware policy has the least validation mean cost is kept.
#: ``cnn``: the small CNN trained with class weights; ``cnn-balanced``: the configuration
#: the quick study chose for the CNN with the balanced SMOTE treatment (cross-validated
#: cost 0.76), given more patience. The study's balanced transformer (0.68) was tried too
#: but trains for about 9 minutes on 2 busy cores, beyond the demo's budget.
#: All train with prefix augmentation so they can score streams.
DEMO_CANDIDATES: dict[str, dict] = {
    "cnn": {
        "model": "cnn",
        "params": {
            "n_conv": 3,
            "kernel": 5,
            "pool": 2,
            "filters": 32,
            "n_layers": 1,
            "n_units": 64,
            "dropout": 0.2,
        },
        "epochs": 60,
        "patience": 15,
        "class_weight": "balanced",
        "prefix_augmentation": 0.5,
    },
    "cnn-balanced": {
        "model": "cnn",
        "params": {
            "n_conv": 7,
            "kernel": 5,
            "pool": 2,
            "n_layers": 1,
            "n_units": 509,
            "dropout": 0.389,
            "weight_decay": 0.055,
        },
        "epochs": 80,
        "patience": 25,
        "treatment": "balanced",
        "prefix_augmentation": 0.5,
    },
}
#: The first candidate (kept for callers that train one classifier).
DEMO_CLASSIFIER: dict = DEMO_CANDIDATES["cnn"]
#: PAA segments of the demo's pre-processing (5000 samples -> 100 rows of 0.6 s).
DEMO_SEGMENTS = 100
#: Episodes of the fresh simulated set (the README compares 200 with the 60 of before and with
#: the benchmark's 1000).
SIM_EPISODES = 200
#: The benchmark profile of the demo's pin-level stage (:data:`agents.benchmark.PROFILES`).
PIN_LEVEL_PROFILE = "demo"


def train_classifier(
    fit: Dataset,
    seed: int = 0,
    epochs: int | None = None,
    progress: Callable[[str], None] = print,
    settings: dict | None = None,
    name: str = "",
) -> Artifact:
    """A classifier fitted on ``fit`` (the classifier part of the training split).

    :param fit: the episodes it is trained on.
    :param seed: its seed.
    :param epochs: its most epochs (None: the settings').
    :param progress: receives the line that says what is trained.
    :param settings: :class:`TimeSeriesClassifier` keyword arguments (default :data:`DEMO_CLASSIFIER`).
    :param name: the candidate's name (:data:`DEMO_CANDIDATES`), said in the progress line.
    """
    settings = dict(DEMO_CLASSIFIER if settings is None else settings)
    if epochs is not None:
        settings["epochs"] = epochs
    # the imbalance treatment too: the candidates differ by it (class weights or SMOTE)
    progress(
        f"classifier{' ' + name if name else ''}: {settings['model']} (class weights "
        f"{settings.get('class_weight') or 'none'}, treatment {settings.get('treatment', TimeSeriesClassifier.treatment)}) "
        f"{settings['params']} for at most {settings['epochs']} epochs on {len(fit)} episodes"
    )
    clf = TimeSeriesClassifier(**settings, seed=seed, device="cpu")
    return train_artifact(
        fit,
        clf,
        Pipeline(channels="ft", segments=DEMO_SEGMENTS),
        meta={"trained_by": "collar-screw demo"},
    )


def choose_candidate(fitted: dict[str, FittedPolicies]) -> str:
    """The candidate whose cost-aware policy has the least validation mean cost (ties: the first)."""
    return min(fitted, key=lambda name: fitted[name].scores["cost_aware"]["mean_cost"])


def candidates_section(chosen: str, scores: dict[str, dict]) -> str:
    """The report's table of the classifier candidates' validation figures."""
    lines = [
        "",
        "## Classifier candidates (validation)",
        "",
        f"Each candidate trained on the classifier part; its policies fitted and scored on the "
        f"validation episodes (in-sample for the calibration and the waiting cost). Kept: **{chosen}**, "
        f"the least validation mean cost of the cost-aware policy. The test set played no part.",
        "",
        "| candidate | parameters | temperature | cost_aware cost | mounted precision | jammed recall "
        "| earliness | full_length cost | mounted precision | jammed recall |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in scores.items():
        ca, fl = s["cost_aware"], s["full_length"]
        lines.append(
            f"| {name} | {s['parameters']} | {s['calibration temperature']:.2f} | {ca['mean_cost']:.3f} "
            f"| {ca['mounted_precision']:.3f} | {ca['jammed_recall']:.3f} | {ca['earliness']:.2f} "
            f"| {fl['mean_cost']:.3f} | {fl['mounted_precision']:.3f} | {fl['jammed_recall']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def pin_level_section(results: dict) -> str:
    """The report's pin-level table (:func:`agents.benchmark.run_benchmark`'s results), each
    set's best early policy against ``full_length`` in a sentence computed from the numbers."""
    protocol = results["protocol"]
    config = protocol["config"]
    n_agents = len(config["rl_seeds"]) if config["rl"] else 0
    agents = {0: "no RL agent", 1: "one PPO agent"}.get(n_agents, f"{n_agents} PPO agents")
    if config["dqn"] and n_agents:
        agents += " and DQN"
    peers = "with" if config["peers"] else "without"
    lines = [
        "",
        "## At the level of a pin (`pin_level/`)",
        "",
        "The line's economics (`CollarScrewLine-v0`): an abort is followed by a fresh attempt on the "
        f"same pin, and the pin goes to manual rework after {DEFAULT_LINE_COSTS.max_aborts} aborts, so "
        "aborting everything never finishes the job. Priced by `collar-screw benchmark`'s protocol at "
        f"its `{protocol['profile']}` profile: the streaming belief on "
        + " and ".join(f"`{i}`" for i in config["inputs"])
        + f" cross-fitted on {protocol['n_fitting']} episodes, its rules and {agents} fitted on "
        f"{protocol['n_deciding']}, {peers} aeon's peers. The same test split and fresh set as "
        "the single-attempt tables below; every table, figure and target in `pin_level/report.md`.",
    ]
    failure = results["failure_rate"]
    for name, block in results["sets"].items():
        pols = block["policies"]
        early = {n: p for n, p in pols.items() if is_early(n)}
        lines += ["", f"### {name.capitalize()} set ({block['n_episodes']} pins)", ""]
        lines += table(pols)
        if early:
            best = min(early, key=lambda n: early[n]["mean_cost"])
            b, ref = early[best], pols[early[best]["paired_to"]]
            d = b["paired_cost_difference"]
            verdict = (
                "entirely below 0: deciding early pays here"
                if d[2] < 0
                else "entirely above 0: deciding early costs more here"
                if d[1] > 0
                else f"which includes 0: on {block['n_episodes']} pins this does not show a difference "
                f"(the benchmark's fresh set has {FRESH_EPISODES})"
            )
            lines += ["", f"Best early policy **{best}**: {b['mean_cost']:.3f} per pin against "
                      f"{early[best]['paired_to']}'s {ref['mean_cost']:.3f} ({b['mean_cost'] / ref['mean_cost']:.2f}x); "
                      f"paired difference {d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}], {verdict}. Its abort "
                      f"rate {b['abort_rate']:.3f} against a failure rate of {failure[name]:.3f}."]  # fmt: skip
    lines += ["", "The sections below price single attempts (`CollarScrew-v0`, the paper's setting), "
              "where an abort ends the matter and aborting everything can look cheap."]  # fmt: skip
    return "\n".join(lines) + "\n"


def pin_level_skipped(train: Dataset, sim_episodes: int, profile: str) -> str | None:
    """Why the pin-level stage cannot run on this training split (None: it can), known before
    any training, so the demo says so at the start instead of failing after its other stages."""
    if not sim_episodes:
        return "it plays the fresh simulated set, and sim_episodes is 0"
    folds = PROFILES[profile].folds
    counts = train.class_counts()
    if min(counts.values()) < folds:
        return (
            f"cross-fitting over {folds} folds needs at least {folds} training episodes of each "
            f"class, and the training split has {counts}"
        )
    return None


def fresh_simulated_set(n: int, seed: int = FRESH_SEED) -> Dataset:
    """``n`` newly simulated episodes for evaluation only."""
    from collar_gym.simulation import simulate_dataset

    return simulate_dataset(n, seed=seed)


def run_demo(
    out: str | Path,
    data: str | Path | None = None,
    rl_timesteps: int = 40_000,
    sim_episodes: int = SIM_EPISODES,
    epochs: int | None = None,
    seed: int = 0,
    progress: Callable[[str], None] = print,
    pin_level: str | None = PIN_LEVEL_PROFILE,
) -> dict:
    """Run the demo end to end (see the module docstring) and return its results.

    :param out: output folder: ``report.md``, ``results.json``, PNGs, ``classifier/``, ``rl/``,
        ``pin_level/`` (:func:`~agents.common.run_folder.start_run`: an earlier demo run there is
        replaced, any other non-empty folder refused).
    :param data: a dataset folder in the public layout; None: the embedded default.
    :param rl_timesteps: the single-attempt PPO's environment steps (the pin level's PPO takes
        its profile's ``rl_timesteps``).
    :param sim_episodes: episodes of the fresh simulated set (seed
        :data:`~agents.benchmark.FRESH_SEED`, the benchmark's; 0: none).
    :param epochs: the classifier's most epochs (None: :data:`DEMO_CLASSIFIER`'s).
    :param seed: seed of the classifier and of both PPO agents.
    :param progress: receives progress lines.
    :param pin_level: the benchmark profile of the pin-level stage (None: skip it). It is
        skipped too, and said so at the start, where :func:`pin_level_skipped` gives a reason:
        no fresh simulated set (``sim_episodes`` 0), or too few training episodes of a class.
    """
    from collar_gym.sources import describe_source, resolve_dataset

    timings: dict[str, float] = {}
    started = time.perf_counter()

    def stage(name: str, t0: float) -> None:
        timings[name] = round(time.perf_counter() - t0, 1)
        progress(f"[{time.perf_counter() - started:6.0f} s] {name} done in {timings[name]:.0f} s")

    mode = compatible_mkl()  # before torch computes: MKL's kernels alike on every x86 CPU
    t0 = time.perf_counter()
    source = describe_source(data)
    progress(f"data: {source}")
    dataset = resolve_dataset(data)
    settings = dict(data=source, rl_timesteps=rl_timesteps, sim_episodes=sim_episodes,
                    epochs=epochs, seed=seed, pin_level=pin_level)  # fmt: skip
    out = start_run(out, "demo", settings, progress)
    if caveat(mode):
        progress(caveat(mode))
    train, test = dataset.train_test_split()
    fit, validation = split_validation(train)
    progress(
        f"data: {len(dataset)} episodes {dataset.class_counts()}: {len(fit)} classifier, {len(validation)} validation, {len(test)} test"
    )
    skipped = pin_level_skipped(train, sim_episodes, pin_level) if pin_level else "switched off"
    if pin_level and skipped:
        progress(f"pin level: skipped ({skipped})")
    stage("data", t0)

    candidates = {}
    for name, settings in DEMO_CANDIDATES.items():
        t0 = time.perf_counter()
        artifact = train_classifier(fit, seed, epochs, progress, settings, name)
        stage(f"classifier {name}", t0)
        t0 = time.perf_counter()
        fitted = fit_policies(scorer_factory(artifact), dataset, validation, progress=progress)
        stage(f"validation {name}", t0)
        candidates[name] = (artifact, fitted)
    chosen = choose_candidate({name: f for name, (_, f) in candidates.items()})
    artifact, fitted = candidates[chosen]
    artifact.save(out / "classifier")
    progress(f"classifier: chose {chosen} (least validation mean cost of the cost-aware policy)")
    candidate_scores = {
        name: {"parameters": a.n_params, "calibration temperature": f.calibration["temperature"]}
        | f.scores
        for name, (a, f) in candidates.items()
    }

    t0 = time.perf_counter()
    config = rl.RLConfig(total_timesteps=rl_timesteps, seed=seed, stride=STRIDE, window=WINDOW)
    progress(
        f"RL: {config.algo.upper()} on the belief observation, {rl_timesteps} steps on {len(validation)} validation episodes"
    )
    rl.train(dataset, config, out / "rl", belief=fitted.belief, episodes=validation.ids)
    rl.record_classifier(out / "rl", artifact, out / "classifier", fitted.belief)
    stage("rl", t0)

    simulated = None
    if sim_episodes:
        t0 = time.perf_counter()
        progress(f"simulating {sim_episodes} fresh episodes (seed {FRESH_SEED})")
        simulated = fresh_simulated_set(sim_episodes)
        stage("fresh simulation", t0)

    lead = []
    pin_results = None
    if not skipped:
        t0 = time.perf_counter()
        progress(f"pin level: the benchmark's {pin_level} profile into {out / 'pin_level'}")
        pin_results = run_benchmark(
            out / "pin_level", dataset, pin_level, fresh=simulated,
            overrides={"rl_seeds": (seed,)}, progress=lambda line: progress(f"  {line}"),
        )  # fmt: skip
        lead.append(pin_level_section(pin_results))
        stage("pin level", t0)

    t0 = time.perf_counter()
    meta = {
        "data": source,
        "episodes": f"{len(dataset)} ({len(fit)} classifier / {len(validation)} validation / {len(test)} test)",
        "classifier": f"{chosen} ({artifact.model_name}, {artifact.n_params} parameters, {DEMO_SEGMENTS} PAA segments)",
        "rl": f"{config.algo.upper()}, belief observation, {rl_timesteps} steps",
        "fresh simulated episodes": sim_episodes,
        "pin level": f"benchmark profile {pin_level} (pin_level/)"
        if pin_results
        else f"not run: {skipped}",
        "numerics": numerics(mode),
        "timings_s": dict(timings),  # the stages before; evaluate adds evaluation_seconds
    }
    results = evaluate(
        artifact, dataset, out, out / "rl", simulated, progress=progress, meta=meta, fitted=fitted,
        extra={"candidates": {"chosen": chosen, "validation": candidate_scores}}
        | ({"pin_level": {"sets": pin_results["sets"], "targets": pin_results["targets"]}}
           if pin_results else {}),
        sections=[candidates_section(chosen, candidate_scores)], lead=lead,
    )  # fmt: skip
    stage("evaluation", t0)
    timings["total"] = round(time.perf_counter() - started, 1)
    progress(f"demo finished in {timings['total']:.0f} s: {out / 'report.md'}")
    return results
