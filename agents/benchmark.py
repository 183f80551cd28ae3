"""``collar-screw benchmark``: a fixed, versioned protocol for early decisions.

Protocol :data:`PROTOCOL_VERSION`:

1. **Data**: the default dataset (or ``data``); its training split is the fitting set
   (the paper-size setting), optionally with ``train_episodes`` more simulated episodes
   (seed :data:`TRAIN_SIM_SEED`, never in the test sets). Test sets: the test split, and
   a fixed fresh simulated set of :data:`FRESH_EPISODES` episodes (seed
   :data:`FRESH_SEED`, cached like the default data; ``fresh_episodes`` a larger set, whose
   first episodes are the default's, for narrower intervals).
2. **Beliefs**, for each input set (``ft``, ``ft+kin``): the streaming belief model
   cross-fitted over :data:`FOLDS` folds of the fitting set (out-of-fold beliefs of every
   fitting episode) and trained on all of it, with its end head (the verdict on a complete
   recording, the belief at each episode's last step); calibration (bias-corrected
   temperature scaling) on the out-of-fold beliefs before the last step.
3. **Decisions**, every one fitted on the same episodes: the fitting set's out-of-fold
   traces and, beside them, ``policy_episodes`` more simulated episodes (seed
   :data:`POLICY_SIM_SEED`; when the fitting set holds no simulated ones) scored by the
   final belief model, which never saw them. Rules per cost formulation (``pin``: abort ->
   fresh attempt, the benchmark's headline; ``single``: CollarScrew-v0's matrix):
   threshold sweep, cost-aware tables, least-squares Monte Carlo stopping, the last two
   committing early only "jammed" (:class:`~agents.stopping.JamsFirst`), the baselines;
   RL agents (:mod:`agents.rl_line`) on the pin level, each the model of the lowest
   expected pin cost on held-out validation pins (protocol 3 scored them on one seeded
   retry draw), its environments seeded ``1000 * seed + i`` and its advice fitted without
   its validation pins (protocol 5 seeded them ``seed + i`` whatever its ``env_seed``, and
   fitted the advice on every decision episode); aeon's peer early classifiers
   (:mod:`agents.peers`). Beside them, not a row: a new user's PPO
   (:mod:`agents.new_user`, SB3's defaults straight on ``CollarScrewLine-v0``, the README's
   example), trained on the dataset's training split and played on its test split.
4. **Scores** on both test sets with the environment's costs (:mod:`agents.scoring`;
   pin ``i`` starts with episode ``i``, and its retries, uniform draws from the set as
   :func:`~collar_gym.envs.retry_plan` draws them, are integrated out exactly; protocol 2
   played one seeded draw):
   ``results.json``, ``report.md`` with the targets checked from the numbers and how soon
   each belief shows each set's jams (:func:`~agents.scoring.jam_visibility`), PNGs.
5. **Numerics**: torch's MKL in its compatible mode (:func:`~classifiers.numerics.compatible_mkl`),
   in which MKL documents the same results on every x86 CPU; the mode in force and the CPU are
   recorded (``protocol.numerics``), and a run in another mode says so (protocol 4 ran in MKL's
   default mode, in which the agents trained otherwise on two machines).
6. **Belief seeds**: steps 2 and 3 again for each of ``belief_seeds`` (other torch seeds of
   the belief models), the rules that read a belief scored on both test sets, so the report
   says on how many beliefs the rules' cheapest early policy meets each target; the tables
   hold the protocol's own belief alone.

Rows are named ``<policy>[<inputs>]``; ``full_length[...]`` is the same model's verdict at
the end of the recording, so an early policy's gain comes from deciding early. Rows that
need no belief carry no inputs: ``always_mounted``, ``abort_at_contact`` and the true
outcome committed at the first contact (``oracle``) and at the end (``oracle_at_end``),
which together price what the timing alone is worth.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

from agents import peers
from agents.calibration import fit_bias_corrected
from agents.common.forks import side_by_side
from agents.common.run_folder import start_run
from agents.new_user import TIMESTEPS as NEW_USER_TIMESTEPS
from agents.new_user import train_and_score as new_user_ppo
from agents.scoring import VISIBILITY_LEVELS, jam_visibility, paired, score
from agents.stopping import (
    Formulation,
    Oracle,
    OracleAtEnd,
    Rule,
    decide,
    fit_rules,
)
from agents.trace_arrays import TraceArrays, concat_traces, trace_arrays
from classifiers.numerics import caveat, compatible_mkl, numerics
from classifiers.streaming import DEFAULT_SETTINGS, INPUTS, TrainSettings, cross_fit
from collar_gym.data import Dataset

PROTOCOL_VERSION = 6
FRESH_SEED = 20_250_505
FRESH_EPISODES = 1000
TRAIN_SIM_SEED = 31_337
#: The policies' simulated episodes: the first fitting episodes of ``--train-episodes 1000``.
POLICY_SIM_SEED = TRAIN_SIM_SEED
FOLDS = 5
#: Policies that may decide before the end of the recording.
EARLY = ("threshold", "cost_aware", "lsmc", "cost_aware_jams", "lsmc_jams", "rl_ppo", "rl_dqn")
#: The rules replayed over the belief's other torch seeds (``belief_seeds``): those that read
#: a belief and may decide early, and their reference.
REPLICATED = ("threshold", "cost_aware", "lsmc", "cost_aware_jams", "lsmc_jams", "full_length")


@dataclass
class BenchmarkConfig:
    """Every setting of a benchmark run (saved in ``results.json``).

    :param fresh_episodes: size of the fresh simulated test set.
    :param train_episodes: extra simulated fitting episodes (0: the training split only).
    :param folds: cross-fitting folds.
    :param inputs: the input sets compared.
    :param models: each input set's streaming-model training settings.
    :param peers: fit aeon's peers when aeon is installed.
    :param rl: train the RL agents (:mod:`agents.rl_line`).
    :param rl_timesteps: environment steps per agent.
    :param rl_seeds: seeds of the PPO agents (DQN uses the first).
    :param dqn: train the DQN agent beside them.
    :param rl_inputs: the input set the RL agents observe.
    :param new_user: train and score a new user's PPO (:mod:`agents.new_user`: SB3's
        defaults and ``MultiInputPolicy`` straight on ``CollarScrewLine-v0``, the README's
        example), one per seed of ``rl_seeds``, on the dataset's training split; scored on
        its test split.
    :param new_user_timesteps: its environment steps (the example's).
    :param policy_episodes: simulated episodes (seed :data:`POLICY_SIM_SEED`, cached) that
        the rules, the peers and the RL agents are fitted on besides the fitting set when
        that holds no simulated ones (``train_episodes`` 0), scored by the final streaming
        model, which never saw them; the belief itself learns from the fitting set alone
        (the paper-size setting). Protocol 1 gave them to the RL agents only. An override of
        it beside ``train_episodes`` is refused: it would go unused.
    :param belief_seeds: more torch seeds of the belief models (each model's own
        :attr:`~classifiers.streaming.TrainSettings.seed` is the protocol's): for each, the
        beliefs and the rules of :data:`REPLICATED` again (:func:`belief_seed_rows`), side by
        side, so the report says on how many beliefs the rules meet each target. No row of
        the tables changes with them.
    """

    fresh_episodes: int = FRESH_EPISODES
    train_episodes: int = 0
    folds: int = FOLDS
    inputs: tuple[str, ...] = ("ft", "ft+kin")
    models: dict[str, TrainSettings] = field(default_factory=lambda: dict(DEFAULT_SETTINGS))
    peers: bool = True
    rl: bool = True
    rl_timesteps: int = 150_000
    rl_seeds: tuple[int, ...] = (0, 1)
    dqn: bool = True
    rl_inputs: str = "ft+kin"
    new_user: bool = True
    new_user_timesteps: int = NEW_USER_TIMESTEPS
    policy_episodes: int = 1000
    belief_seeds: tuple[int, ...] = (1, 2, 3, 4)


#: Profiles: ``full`` (the protocol), ``demo`` (the pin-level stage of ``collar-screw demo``:
#: the ``ft+kin`` belief, its rules and one PPO agent, fitted on the training split alone; a
#: few minutes) and ``tiny`` (seconds; the test suite's).
PROFILES: dict[str, BenchmarkConfig] = {
    "full": BenchmarkConfig(),
    "demo": BenchmarkConfig(
        inputs=("ft+kin",),
        peers=False,
        rl_seeds=(0,),
        dqn=False,
        new_user=False,
        policy_episodes=0,
        belief_seeds=(),
    ),
    "tiny": BenchmarkConfig(
        fresh_episodes=6,
        folds=3,
        models={
            "ft": TrainSettings(epochs=2, hidden=8),
            "ft+kin": TrainSettings(epochs=2, hidden=8, kernels=16),
        },
        peers=False,
        rl=False,
        rl_timesteps=300,
        rl_seeds=(0,),
        new_user=False,
        new_user_timesteps=64,
        policy_episodes=0,
        belief_seeds=(1,),
    ),  # fmt: skip
}


def _flat(settings: dict, prefix: str = "") -> dict:
    out: dict = {}
    for key, value in settings.items():
        if isinstance(value, dict):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def differences(config: BenchmarkConfig, profile: str) -> dict[str, list]:
    """The settings in which ``config`` differs from ``profile``'s, by dotted name
    (``models.ft+kin.seed``): ``[this run's, the profile's]``."""
    run, base = _flat(asdict(config)), _flat(asdict(PROFILES[profile]))
    return {k: [run.get(k), base.get(k)] for k in sorted(run.keys() | base.keys())
            if run.get(k) != base.get(k)}  # fmt: skip


def calibrate_traces(traces: TraceArrays) -> tuple[TraceArrays, dict]:
    """Bias-corrected temperature scaling fitted on the traces' steps after first contact
    whose belief is the network's (each episode weighing 1); the recalibrated traces and the
    fit."""
    mask = traces.ready & traces.before_end()
    counts = mask.sum(axis=1)
    keep = counts > 0
    proba = traces.raw[mask]
    labels = np.repeat(traces.labels[keep], counts[keep])
    weights = np.repeat(1.0 / counts[keep], counts[keep])
    temperature, bias = fit_bias_corrected(proba, labels, weights)
    return traces.recalibrate(temperature, bias), {
        "temperature": temperature,
        "bias": bias.tolist(),
    }


def fit_beliefs(
    fitting: list,
    extra: list,
    sets: dict[str, list],
    inputs: str,
    settings: TrainSettings,
    folds: int,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, TraceArrays], TraceArrays, dict]:
    """Step 2 for one input set: the belief cross-fitted on ``fitting`` and calibrated.

    :param fitting: the fitting episodes.
    :param extra: more episodes the decisions are fitted on, scored by the final model.
    :param sets: the test sets' episodes by name.
    :param inputs: a key of :data:`~classifiers.streaming.INPUTS`.
    :param settings: the belief's training settings.
    :param folds: cross-fitting folds.
    :param progress: receives a line per model.
    :return: each test set's calibrated traces, the traces the decisions are fitted on (the
        out-of-fold ones, then ``extra``'s) and the calibration.
    """
    cf = cross_fit(fitting, inputs, folds, settings, progress=progress)
    oof_end = np.array([cf.oof_end[e.id] for e in fitting]) if cf.oof_end else None
    oof, calibration = calibrate_traces(
        trace_arrays(fitting, [cf.oof[e.id] for e in fitting], end=oof_end)
    )
    scored = partial(  # episodes -> the final model's calibrated beliefs
        trace_arrays,
        model=cf.model,
        temperature=calibration["temperature"],
        bias=np.asarray(calibration["bias"]),
    )
    tested = {name: scored(eps) for name, eps in sets.items()}
    return tested, concat_traces([oof, scored(extra)]) if extra else oof, calibration


def belief_seed_rows(
    seed: int, fitting: list, extra: list, sets: dict[str, list], config: BenchmarkConfig
) -> dict:
    """Steps 2 and 3 again with the belief's torch seed ``seed``, for every input set: each
    test set's pin-level rows of the rules in :data:`REPLICATED`, each paired to the
    ``full_length`` of its own belief (no RL agents, no peers).

    :param seed: torch's seed of every belief model (:attr:`TrainSettings.seed`).
    :param fitting: the fitting episodes.
    :param extra: the policies' simulated episodes.
    :param sets: the test sets' episodes by name.
    :param config: the run's settings (input sets, models, folds).
    :return: ``{set: {"n_episodes": n, "policies": {row: summary}}}``, as ``results["sets"]``.
    """
    rows: dict = {name: {"n_episodes": len(eps), "policies": {}} for name, eps in sets.items()}
    costs: dict[str, dict[str, np.ndarray]] = {name: {} for name in sets}
    for inputs in config.inputs:
        settings = replace(config.models[inputs], seed=seed)
        tested, fit_traces, _ = fit_beliefs(fitting, extra, sets, inputs, settings, config.folds)
        fitted = fit_rules(fit_traces, Formulation("pin"))
        for set_name, tr in tested.items():
            for rule_name in REPLICATED:
                name = f"{rule_name}[{inputs}]"
                steps, verdicts = decide(fitted.rules[rule_name], tr)
                rows[set_name]["policies"][name], costs[set_name][name] = score(
                    tr, steps, verdicts, fitted.formulation
                )
    for set_name, block in rows.items():
        pair_to_full_length(block["policies"], costs[set_name], config.inputs[0])
    return rows


def pair_to_full_length(policies: dict, costs: dict[str, np.ndarray], default: str) -> None:
    """Add to each summary its paired cost difference to ``full_length`` of the same inputs.

    :param policies: summaries by row name (``<policy>[<inputs>]``, or a shared row's bare name).
    :param costs: each row's per-episode costs, with the ``full_length[...]`` rows.
    :param default: the inputs a shared row (``always_mounted``, the oracles) is paired with.
    """
    for name, summary in policies.items():
        suffix = name[name.index("[") :] if "[" in name else f"[{default}]"
        summary["paired_cost_difference"] = paired(costs[name], costs[f"full_length{suffix}"])
        summary["paired_to"] = f"full_length{suffix}"


def _renamed(data: Dataset, prefix: str) -> Dataset:
    return Dataset([replace(e, id=f"{prefix}{e.id}") for e in data], data.root)


def run_benchmark(
    out: str | Path,
    data: str | Path | Dataset | None = None,
    profile: str = "full",
    train_episodes: int | None = None,
    fresh: Dataset | None = None,
    overrides: dict | None = None,
    progress: Callable[[str], None] = print,
) -> dict:
    """Run the protocol (see the module docstring); write and return the results.

    :param out: output folder: ``results.json``, ``report.md``, PNGs, ``rl/``
        (:func:`~agents.common.run_folder.start_run`: an earlier benchmark run there is replaced,
        any other non-empty folder refused).
    :param data: a dataset folder or ``Dataset``; None: the default dataset.
    :param profile: a key of :data:`PROFILES`.
    :param train_episodes: extra simulated fitting episodes (overrides the profile's).
    :param fresh: the fresh test set (default: the cached simulated set of the protocol).
    :param overrides: :class:`BenchmarkConfig` fields to change (e.g. ``{"rl": False}``).
    :param progress: receives progress lines.
    """
    from agents import figures_benchmark, report_benchmark
    from collar_gym.simulation.dataset import cached_dataset
    from collar_gym.sources import describe_source, resolve_dataset

    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}: expected one of {sorted(PROFILES)}")
    config = replace(PROFILES[profile], **(overrides or {}))
    if train_episodes is not None:
        config.train_episodes = int(train_episodes)
    own, seeds = sorted({s.seed for s in config.models.values()}), list(config.belief_seeds)
    if len(set(seeds)) < len(seeds) or set(own) & set(seeds):
        raise ValueError(f"belief_seeds {seeds}: expected distinct seeds other "
                         f"than the belief models' own {own}")  # fmt: skip
    if (overrides or {}).get("policy_episodes") and config.train_episodes:
        # the simulated fitting episodes' out-of-fold traces already fit every decision
        raise ValueError(f"policy_episodes {config.policy_episodes}: applies only with "
                         f"train_episodes 0 (given {config.train_episodes}, whose traces the "
                         "decisions are fitted on); leave it out")  # fmt: skip
    started = time.perf_counter()
    timings: dict[str, float] = {}

    def stage(name: str, t0: float) -> None:
        timings[name] = round(time.perf_counter() - t0, 1)
        progress(f"[{time.perf_counter() - started:6.0f} s] {name} done in {timings[name]:.0f} s")

    mode = compatible_mkl()
    t0 = time.perf_counter()
    given = isinstance(data, Dataset)
    source = f"{len(data)} episodes given by the caller" if given else describe_source(data)
    dataset = data if given else resolve_dataset(data)
    settings = dict(data=source, profile=profile, train_episodes=train_episodes, overrides=overrides,
                    fresh=None if fresh is None else f"{len(fresh)} episodes given")  # fmt: skip
    out = start_run(out, "benchmark", settings, progress)
    progress(f"data: {source}")
    if caveat(mode):
        progress(caveat(mode))
    train, test = dataset.train_test_split()
    fitting = list(train)
    if config.train_episodes:
        progress(
            f"data: {config.train_episodes} simulated fitting episodes (seed {TRAIN_SIM_SEED})"
        )
        fitting += list(
            _renamed(cached_dataset(config.train_episodes, TRAIN_SIM_SEED), "simtrain-")
        )
    given_fresh = fresh
    if fresh is None:
        progress(
            f"data: the fresh simulated set, {config.fresh_episodes} episodes (seed {FRESH_SEED}; "
            "simulated once, then cached)"
        )
        fresh = cached_dataset(config.fresh_episodes, FRESH_SEED)
    fresh = _renamed(fresh, "fresh-")
    extra: list = []  # the policies' simulated episodes
    if config.policy_episodes and not config.train_episodes:
        progress(f"data: {config.policy_episodes} simulated episodes for the decisions "
                 f"(seed {POLICY_SIM_SEED}; simulated once, then cached)")  # fmt: skip
        extra = list(_renamed(cached_dataset(config.policy_episodes, POLICY_SIM_SEED), "simtrain-"))
    deciding = fitting + extra  # what every decision is fitted on
    sets = {"test": list(test), "simulated": list(fresh)}
    progress(
        f"data: {len(fitting)} fitting episodes, {len(test)} test, {len(fresh)} fresh simulated "
        f"({dataset.class_counts()} in the dataset)"
    )
    stage("data", t0)

    formulations = {"pin": Formulation("pin"), "single": Formulation("single")}
    results: dict = {
        "protocol": {"version": PROTOCOL_VERSION, "profile": profile, "config": asdict(config),
                     "data": source,
                     "fresh_seed": FRESH_SEED if given_fresh is None else None,
                     "data_sources": sorted({e.source for e in train}),
                     "n_policy_episodes": len(extra),
                     "differs_from_profile": differences(config, profile),
                     "n_fitting": len(fitting), "n_deciding": len(deciding),
                     "numerics": numerics(mode)},  # fmt: skip
        "sets": {}, "sets_single_attempt": {}, "fitted": {},
    }  # fmt: skip
    blocks = {"pin": "sets", "single": "sets_single_attempt"}
    for key in blocks.values():
        for name, eps in sets.items():
            results[key][name] = {"n_episodes": len(eps), "policies": {}, "sweep": []}
    costs: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    decisions: dict[tuple[str, str], dict[str, tuple]] = {}
    set_traces: dict[tuple[str, str], TraceArrays] = {}

    def record(
        form: str, inputs: str, set_name: str, name: str, rule: Rule, f: Formulation
    ) -> None:
        traces = set_traces[(inputs, set_name)]
        steps, verdicts = decide(rule, traces)
        summary, c = score(traces, steps, verdicts, f)
        results[blocks[form]][set_name]["policies"][name] = summary
        costs.setdefault((form, set_name), {})[name] = c
        decisions.setdefault((form, set_name), {})[name] = (traces, steps, verdicts)

    for inputs in config.inputs:
        t0 = time.perf_counter()
        progress(
            f"beliefs ({inputs}): cross-fitting over {config.folds} folds of {len(fitting)} episodes"
        )
        tested, fit_traces, calibration = fit_beliefs(
            fitting, extra, sets, inputs, config.models[inputs], config.folds, progress
        )
        progress(f"  calibration ({inputs}): temperature {calibration['temperature']:.2f}")
        for name, tr in tested.items():
            set_traces[(inputs, name)] = tr
            results["sets"][name].setdefault("jam_visibility", {})[inputs] = [
                jam_visibility(tr, level) for level in VISIBILITY_LEVELS
            ]
        stage(f"beliefs {inputs}", t0)
        t0 = time.perf_counter()
        fitted_info = {"calibration": calibration}
        fitted_forms: dict[str, Formulation] = {}  # the formulations with their fitted retry value
        for form, f in formulations.items():
            fitted = fit_rules(fit_traces, f)
            fitted_forms[form] = fitted.formulation
            fitted_info[form] = {
                "retry_value": fitted.formulation.retry_value,
                "threshold": {"threshold": fitted.rules["threshold"].threshold, "k": fitted.rules["threshold"].k},
                "abort_at_contact_verdict": int(fitted.rules["abort_at_contact"].verdict),
                "threshold_search": fitted.search,
            }  # fmt: skip
            for set_name, tr in tested.items():
                for rule_name, rule in fitted.rules.items():
                    shared = rule_name in ("always_mounted", "abort_at_contact")
                    if shared and inputs != config.inputs[0]:
                        continue
                    name = rule_name if shared else f"{rule_name}[{inputs}]"
                    record(form, inputs, set_name, name, rule, fitted.formulation)
                if inputs == config.inputs[0]:  # the true outcome, at contact and at the end
                    for oracle in (Oracle(tr.labels), OracleAtEnd(tr.labels)):
                        record(form, inputs, set_name, oracle.name, oracle, fitted.formulation)
                results[blocks[form]][set_name]["sweep"] += figures_benchmark.sweep(
                    tr,
                    fitted.formulation,
                    inputs,
                    fitted.rules["threshold"].k,
                )
        results["fitted"][inputs] = fitted_info
        stage(f"rules {inputs}", t0)

        if config.peers and peers.available():
            t0 = time.perf_counter()
            for peer in peers.PEERS:
                progress(f"peers ({inputs}): fitting {peer} on {len(deciding)} episodes")
                clf, length = peers.fit_peer(peer, deciding, INPUTS[inputs])
                for set_name, eps in sets.items():
                    rule = peers.peer_rule(peer, clf, length, eps, INPUTS[inputs])
                    for form, f_fit in fitted_forms.items():
                        record(form, inputs, set_name, f"{peer}[{inputs}]", rule, f_fit)
            stage(f"peers {inputs}", t0)

        if config.rl and inputs == config.rl_inputs:
            from agents import rl_line

            t0 = time.perf_counter()
            agents = rl_line.train_agents(
                fit_traces, deciding, config, out / "rl", progress=progress
            )
            for set_name, eps in sets.items():
                tr = set_traces[(inputs, set_name)]
                for agent_name, (agent, run, advice) in agents.items():
                    steps, verdicts = rl_line.agent_decisions(
                        agent, eps, tr, fitting, config=run, advice=advice
                    )
                    # its decisions as played in the environment, at every attempt index:
                    # an agent reads the aborts so far and may decide a retry otherwise
                    summary, pin_costs = score(
                        tr, steps[0], verdicts[0], fitted_forms["pin"], (steps[1:], verdicts[1:])
                    )
                    name = f"{agent_name}[{inputs}]"
                    results["sets"][set_name]["policies"][name] = summary
                    costs[("pin", set_name)][name] = pin_costs
                    decisions[("pin", set_name)][name] = (tr, steps[0], verdicts[0])
            stage("rl", t0)

    if config.belief_seeds:
        t0 = time.perf_counter()
        folder = out / "belief_seeds"
        folder.mkdir()

        def replica(seed: int) -> Callable[[], None]:
            def one() -> None:  # its rows to disk: it may run in a child process
                rows = belief_seed_rows(seed, fitting, extra, sets, config)
                (folder / f"s{seed}.json").write_text(json.dumps(rows, default=_json))

            return one

        progress(f"beliefs and rules again with torch seeds {list(config.belief_seeds)}")
        side_by_side({f"belief seed {seed}": replica(seed) for seed in config.belief_seeds})
        results["belief_seeds"] = {f"s{seed}": json.loads((folder / f"s{seed}.json").read_text())
                                   for seed in config.belief_seeds}  # fmt: skip
        stage("belief seeds", t0)

    if config.new_user:
        t0 = time.perf_counter()
        folders = {seed: out / "new_user_ppo" / f"s{seed}" for seed in config.rl_seeds}

        def new_user(seed: int) -> Callable[[], None]:
            def one() -> None:  # its figures to disk: it may run in a child process
                found = new_user_ppo(dataset, seed, config.new_user_timesteps, out=folders[seed])
                (folders[seed] / "result.json").write_text(json.dumps(found, indent=2))

            return one

        progress(f"a new user's PPO (SB3's defaults, MultiInputPolicy, CollarScrewLine-v0): "
                 f"seeds {list(config.rl_seeds)}, {config.new_user_timesteps} steps each")  # fmt: skip
        side_by_side({f"new user's PPO s{seed}": new_user(seed) for seed in config.rl_seeds})
        results["new_user_ppo"] = {f"s{seed}": json.loads((f / "result.json").read_text())
                                   for seed, f in folders.items()}  # fmt: skip
        stage("new user's PPO", t0)

    if config.peers and not peers.available():
        progress("peers: aeon is not installed (pip install 'collar-gym[peers]'): no peer rows")
    results["peers_available"] = peers.available()
    results["peers_status"] = (
        "not run (this profile)" if not config.peers
        else "included" if peers.available()
        else "ABSENT: aeon is not installed (pip install 'collar-gym[peers]')"
    )  # fmt: skip
    for form, key in blocks.items():
        for set_name in sets:
            pair_to_full_length(
                results[key][set_name]["policies"], costs[(form, set_name)], config.inputs[0]
            )
    results["failure_rate"] = {
        name: float(np.mean([e.label != 0 for e in eps])) for name, eps in sets.items()
    }
    t0 = time.perf_counter()
    for set_name in sets:
        figures_benchmark.cost_earliness(results["sets"][set_name], out / f"cost_vs_earliness_{set_name}.png",
                                         f"pin-level cost versus earliness, {set_name} set")  # fmt: skip
        figures_benchmark.detection_cdfs(decisions[("pin", set_name)], out / f"detection_cdf_{set_name}.png",
                                         f"time of the right verdict, {set_name} set")  # fmt: skip
    timings["total"] = round(time.perf_counter() - started, 1)
    results["timings_s"] = timings
    results["targets"] = report_benchmark.targets(results)
    report_benchmark.write(results, out / "report.md")
    (out / "results.json").write_text(json.dumps(results, indent=2, default=_json))
    stage("report", t0)
    progress(f"benchmark finished in {time.perf_counter() - started:.0f} s: {out / 'report.md'}")
    return results


def _json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
