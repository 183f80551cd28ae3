"""The agents' commands: the ``agents`` group (``train-rl``, ``evaluate``), ``demo``, ``benchmark``.

:data:`agents_app` holds the group; :func:`demo_command` and :func:`benchmark_command` are
top-level commands. The root app (:mod:`agents.cli`) adds them.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from collar_gym.cli.console import console
from collar_gym.cli.options import (
    DataOption,
    SimEpisodesOption,
    classifier_option,
    epochs_option,
    out_option,
    seed_option,
)


def _say(line: str) -> None:
    console.print(line, highlight=False, markup=False)


def _load_classifier(path: Path):
    from classifiers.artifacts import Artifact

    if not path.exists():
        raise FileNotFoundError(
            f"{path}: no classifier artifact (save one with classifiers.artifacts or run the demo)"
        )
    if not path.is_dir():
        raise NotADirectoryError(
            f"{path} is a file: expected a classifier artifact folder (artifact.json, model.pt, "
            "pipeline.json)"
        )
    return Artifact.load(path)


def train_rl_command(
    classifier: Annotated[
        Path | None,
        classifier_option(
            "Classifier artifact folder: needed for --observation belief, refused with window. "
            "Default: none."
        ),
    ] = None,
    data: DataOption = None,
    out: Annotated[
        Path,
        out_option(
            "Output folder: model.zip, rl.json, episodes.json, classifier.json (belief), "
            "checkpoints/, tensorboard/."
        ),
    ] = Path("rl"),
    algo: Annotated[str, typer.Option(help="ppo or dqn.")] = "ppo",
    observation: Annotated[
        str, typer.Option(help="belief (classifier probabilities + time) or window (raw).")
    ] = "belief",
    timesteps: Annotated[int, typer.Option(min=1, help="Environment steps in all.")] = 40_000,
    n_envs: Annotated[int, typer.Option(min=1, help="Vectorised environments.")] = 4,
    seed: Annotated[int, seed_option("Seed of SB3, the environments and the weights.")] = 0,
    checkpoint_freq: Annotated[
        int, typer.Option(min=0, help="Environment steps between checkpoints (0: none).")
    ] = 10_000,
) -> None:
    """Train an RL early-stopping agent on the validation part of the training split.

    The belief agent reads the classifier's calibrated probabilities (temperature fitted on
    the same validation episodes); the window agent reads the environment's raw window.
    """
    from agents import rl
    from agents.common.run_folder import check_out, refuse_inside_run, start_run
    from agents.experiment import scorer_factory
    from agents.validation import (
        STRIDE,
        WINDOW,
        calibrated_belief,
        make_eval_env,
        split_validation,
    )
    from collar_gym.sources import describe_source, resolve_dataset

    config = rl.RLConfig(
        algo=algo, observation=observation, total_timesteps=timesteps, n_envs=n_envs, seed=seed,
        stride=STRIDE, window=WINDOW, checkpoint_freq=checkpoint_freq,
    )  # fmt: skip
    if observation == "belief" and classifier is None:
        raise ValueError("--observation belief needs --classifier (an artifact folder)")
    if observation != "belief" and classifier is not None:
        raise ValueError(f"--observation {observation} reads no classifier: leave out --classifier")
    artifact = _load_classifier(classifier) if classifier is not None else None
    factory = scorer_factory(artifact) if artifact is not None else None
    refuse_inside_run(out)
    check_out(out, "agents train-rl")  # before the minutes the belief's calibration takes
    dataset = resolve_dataset(data)
    _, validation = split_validation(dataset.split("train"))
    belief = None
    if factory is not None:
        env = make_eval_env(dataset, "train")
        belief, _, _ = calibrated_belief(factory, env, validation, progress=_say)
        env.close()
    settings = dict(
        classifier=classifier, data=describe_source(data), config=asdict(config.resolved())
    )
    out = start_run(out, "agents train-rl", settings, _say)
    if artifact is not None:  # first: a checkpoint of a run stopped early is checked as well
        rl.record_classifier(out, artifact, classifier, belief)
    _say(
        f"training {algo.upper()} ({observation} observation) for {timesteps} steps on {len(validation)} validation episodes"
    )
    model = rl.train(dataset, config, out, belief=belief, episodes=validation.ids)
    if model.num_timesteps != timesteps:  # SB3 learns in whole rollouts (PPO) or env steps
        _say(f"trained {model.num_timesteps} steps: {timesteps} rounded up to whole rollouts")
    written = [f"saved {out / 'model.zip'}"]  # and what else the run wrote (no checkpoints at 0)
    for folder, what in (("tensorboard", "TensorBoard logs"), ("checkpoints", "checkpoints")):
        if (out / folder).is_dir():
            written.append(f"{what} in {out / folder}")
    _say("; ".join(written))


def evaluate_command(
    classifier: Annotated[Path, classifier_option("Classifier artifact folder.")],
    data: DataOption = None,
    rl_model: Annotated[
        Path | None,
        typer.Option("--rl", help="Folder written by train-rl. Default: none (no RL agent)."),
    ] = None,
    sim_episodes: SimEpisodesOption = 0,
    out: Annotated[Path, out_option("Output folder: results.json, report.md, PNGs.")] = Path(
        "agents-eval"
    ),
) -> None:
    """Fit the policies on validation and evaluate them all on the test split (and fresh simulations)."""
    from agents import rl
    from agents.common.run_folder import check_out, refuse_inside_run, start_run
    from agents.demo import fresh_simulated_set
    from agents.experiment import evaluate, scorer_factory
    from agents.validation import WINDOW
    from collar_gym.sources import describe_source, resolve_dataset

    refuse_inside_run(out)
    check_out(out, "agents evaluate")  # before the data loads (minutes on first use)
    artifact = _load_classifier(classifier)
    scorer_factory(artifact)  # the channels it needs, checked before anything is replaced
    if rl_model is not None:
        run = rl.load(rl_model, env_id="CollarScrew-v0")[1]
        if run.observation == "belief":
            rl.check_classifier(rl_model, artifact)
        elif run.window != WINDOW:  # else refused by its first step, after the policies' fit
            raise ValueError(
                f"{rl_model}: the agent learned on windows of {run.window} samples (its rl.json); "
                f"agents evaluate shows windows of {WINDOW}: train it with window {WINDOW}"
            )
    dataset = resolve_dataset(data)
    source = describe_source(data)
    settings = dict(classifier=classifier, data=source, rl=rl_model, sim_episodes=sim_episodes)
    out = start_run(out, "agents evaluate", settings, _say)
    simulated = fresh_simulated_set(sim_episodes) if sim_episodes else None
    meta = {
        "data": source,
        "classifier": str(classifier),
        "rl": None if rl_model is None else str(rl_model),
    }
    evaluate(artifact, dataset, out, rl_model, simulated, progress=_say, meta=meta)


def demo_command(
    out: Annotated[
        Path,
        out_option("Output folder: report.md, results.json, PNGs, classifier/, rl/, pin_level/."),
    ] = Path("demo"),
    data: DataOption = None,
    rl_timesteps: Annotated[
        int,
        typer.Option(
            min=1,
            help="The single-attempt PPO's environment steps (the pin level's follow its profile).",
        ),
    ] = 40_000,
    sim_episodes: SimEpisodesOption = 200,  # agents.demo.SIM_EPISODES (a test keeps them equal)
    epochs: Annotated[
        int | None, epochs_option("each candidate classifier's own (60 and 80)")
    ] = None,
    seed: Annotated[int, seed_option("Seed of the classifier and of both PPO agents.")] = 0,
    pin_level: Annotated[
        bool,
        typer.Option(
            help="Also price the pin level with the benchmark's demo profile (pin_level/; a few minutes)."
        ),
    ] = True,
) -> None:
    """The whole task: data, a classifier, every policy, an RL agent, evaluation and report."""
    from agents.common.run_folder import check_out, refuse_inside_run
    from agents.demo import PIN_LEVEL_PROFILE, run_demo

    refuse_inside_run(out)
    check_out(out, "demo")  # before the data loads (minutes on first use)
    run_demo(
        out, data, rl_timesteps, sim_episodes, epochs, seed, progress=_say,
        pin_level=PIN_LEVEL_PROFILE if pin_level else None,
    )  # fmt: skip


def benchmark_command(
    out: Annotated[Path, out_option("Output folder: report.md, results.json, PNGs, rl/.")] = Path(
        "benchmark"
    ),
    data: DataOption = None,
    train_episodes: Annotated[
        int, typer.Option(min=0, help="Extra simulated fitting episodes (never in the test sets).")
    ] = 0,
    profile: Annotated[
        str,
        typer.Option(
            help="full (the protocol), demo (the demo's pin-level stage) or tiny (seconds)."
        ),
    ] = "full",
    fresh_episodes: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Episodes of the fresh simulated set (default: the profile's). A larger set "
            "narrows every interval; its first episodes are the default set's.",
        ),
    ] = None,
    policy_episodes: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Simulated episodes the decisions are also fitted on when --train-episodes is "
            "0 (default: the profile's; 0 fits them on the data alone).",
        ),
    ] = None,
    no_rl: Annotated[
        bool, typer.Option("--no-rl", help="Skip the RL agents and the new user's PPO.")
    ] = False,
) -> None:
    """The fixed early-decision protocol: every policy on the test split and a fresh simulated set."""
    from agents.benchmark import run_benchmark
    from agents.common.run_folder import check_out, refuse_inside_run

    refuse_inside_run(out)
    check_out(out, "benchmark")  # before the data loads (minutes on first use)
    overrides: dict = {"rl": False, "new_user": False} if no_rl else {}
    if fresh_episodes is not None:
        overrides["fresh_episodes"] = fresh_episodes
    if policy_episodes is not None:
        overrides["policy_episodes"] = policy_episodes
    run_benchmark(out, data, profile, train_episodes, progress=_say, overrides=overrides or None)


agents_app = typer.Typer(
    help="Early-decision policies, RL early stopping and their evaluation.", no_args_is_help=True
)
agents_app.command("train-rl")(train_rl_command)
agents_app.command("evaluate")(evaluate_command)
