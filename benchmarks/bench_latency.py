"""Per-step decision latency of each model, batch 1, on the CPU with one torch thread.

For each model at a representative configuration (below; ``--params FILE`` replaces them
with a study's chosen configurations), on the default pre-processing (sync, 5000 samples,
PAA to 200 segments of 25 samples, 7 channels F/T + rotation):

- ``forward``: one evaluation of the module itself on a full (1, 200, 7) held input (for the
  LSTM: one recurrent step of one new row), the eager PyTorch reference;
- ``update``: :meth:`OnlineScorer.update` per 12 ms sample while 60 s episodes stream in,
  everything included (incremental contact detection and PAA of the new samples, the model
  when a segment completes, through its trace unless ``--no-trace``); 4 % of the samples
  complete a segment, so the p99 is the cost of those steps; ``seg p99`` is the CPU-time p99
  of the segment-completing steps alone (stricter: the model runs on every one of them).

Each is timed two ways: wall time, and the thread's CPU time (``time.thread_time_ns``; torch
runs on the calling thread with one thread). On a shared machine the wall-time p99 counts
the time other processes held the core (preemption), the CPU-time p99 what the step itself
costs, which is the wall time on a dedicated core; the goal is judged on the CPU time and
both are printed. Times are in ms and as a fraction of the 12 ms control cycle (goal: p99
<= 0.1 cycle for all but the largest ViT, an absolute goal), and against references measured
in the same run: ``update``'s p99 against the pipeline's own ``transform_prefix`` on a fixed
60 s stream (whatever ``--seconds``), ``forward``'s p99 against a fixed one-thread torch
workload (``Linear(128, 128)`` on a (1, 200, 128) input, :data:`REFERENCE_WIDTH`), and
``seg p99`` against ``forward``'s p50. Both paths are warmed up untimed first
(:data:`WARM_UP` forward passes, and the first stream until :data:`WARM_UP` segments
completed or it ends: a ``--seconds`` under 4.2 completes fewer).

Run: ``python benchmarks/bench_latency.py [--params chosen.json] [--repeats 300]
[--no-trace] [--only vit,cnn] [--episodes 3]``
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from arguments import at_least, number_at_least, parser_for  # beside this script

from classifiers import Artifact, OnlineScorer, TimeSeriesClassifier
from classifiers.estimator import hold_after
from classifiers.models import MODELS
from collar_gym.data import CHANNELS, CLASSES, SAMPLE_PERIOD, Dataset, Episode
from collar_gym.preprocessing.pipeline import DEFAULT_LENGTH, DEFAULT_SEGMENTS, Pipeline

CYCLE_MS = SAMPLE_PERIOD * 1000
#: The streamed episodes' sample of first contact.
CONTACT = 100
#: The shortest stream that completes a segment after its contact (``seg p99`` needs one).
MIN_SECONDS = round((CONTACT + DEFAULT_LENGTH // DEFAULT_SEGMENTS) * SAMPLE_PERIOD, 3)
#: The length of the stream of ``update``'s reference (fixed: the ratio means the same always).
REFERENCE_SECONDS = 60.0
#: Untimed calls before the timed ones: forward passes, and segments streamed through update
#: (the first calls of a traced module run cold, 3-9 ms).
WARM_UP = 10
#: The fixed torch workload ``forward`` is compared with: a linear layer of this width on
#: every row of a (1, 200, width) input, on one thread.
REFERENCE_WIDTH = 128

#: Representative configurations, sized like the paper's chosen models where it gives
#: their parameter counts (MLP 7.31 M, CNN 94.4 k, Transformer 10.3 k, ViT 16.7 M).
CONFIGS: dict[str, tuple[str, dict]] = {
    "mlp": ("mlp", {"n_layers": 3, "n_units": 512}),
    "mlp-paper-size": ("mlp", {"n_layers": 2, "n_units": 2048}),
    "cnn": ("cnn", {"n_conv": 3, "kernel": 5, "pool": 2, "n_layers": 1, "n_units": 128}),
    "lstm": ("lstm", {"n_lstm": 2}),
    "transformer": ("transformer", {"n_encoder": 2, "kernel": 8, "d_model": 16}),
    "vit": ("vit", {"kernel": 2, "pool": 2, "d_model": 32, "n_layers": 2}),
    "vit-d64": ("vit", {"kernel": 2, "pool": 2, "d_model": 64, "n_layers": 2}),
    "vit-largest": ("vit", {"kernel": 2, "pool": 2, "d_model": 256, "n_layers": 4}),
    "transformer-largest": ("transformer", {"n_encoder": 8, "kernel": 16, "d_model": 256}),
}


def stream_episode(i: int, outcome: str, seconds: float = 60.0, contact: int = CONTACT) -> Episode:
    """A free-air start, then contact forces: enough to exercise the whole pipeline."""
    rng = np.random.default_rng(i)
    n = int(seconds / SAMPLE_PERIOD)
    s = rng.normal(scale=0.05, size=(n, len(CHANNELS)))
    s[contact:] += np.cumsum(rng.normal(scale=0.3, size=(n - contact, len(CHANNELS))), axis=0)
    s[contact:, CHANNELS.index("fz")] += 15.0
    return Episode(f"b{i}", outcome, s.astype(np.float32), np.arange(n) * SAMPLE_PERIOD)


def percentiles(ns: list[int]) -> tuple[float, float]:
    """p50 and p99 in ms of times in ns."""
    a = np.asarray(ns) / 1e6
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def timed(fn, *args) -> tuple[int, int]:
    """Wall and thread-CPU nanoseconds of one call."""
    w, c = time.perf_counter_ns(), time.thread_time_ns()
    fn(*args)
    return time.perf_counter_ns() - w, time.thread_time_ns() - c


def decide(net: torch.nn.Module, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """What a fixed-input model computes when a segment completes: the held prefix's logits."""
    return net(hold_after(x, lengths), lengths)


def load_configs(path: Path | None) -> dict[str, tuple[str, dict]]:
    """``{model: params}``, or a study's ``results.json`` (the first run of each model).

    :raises OSError: when the file cannot be read.
    :raises ValueError: when it is not JSON of either form.
    """
    if path is None:
        return CONFIGS
    data = json.loads(path.read_text())
    try:
        if "runs" in data:
            found = [(run["model"], run["params"]) for run in data["runs"]]
        else:
            found = list(data.items())
    except (AttributeError, KeyError, TypeError) as error:
        raise ValueError(
            f"expected {{model: params}} or a study's results.json ({error!r})"
        ) from None
    chosen: dict[str, tuple[str, dict]] = {}
    for model, params in found:
        if not (isinstance(model, str) and model in MODELS and isinstance(params, dict)):
            raise ValueError(
                f"{model!r}: {params!r}: expected a model of {list(MODELS)} and its params"
            )
        chosen.setdefault(model, (model, params))
    if not chosen:
        raise ValueError("no configuration in it")
    return chosen


def reference_ms(repeats: int) -> float:
    """The median thread-CPU ms of the fixed torch workload (see :data:`REFERENCE_WIDTH`)."""
    g = torch.Generator().manual_seed(0)  # its own generator: the models' draws stay as they were
    x, w, b = (torch.randn(*shape, generator=g) for shape in
               ((1, 200, REFERENCE_WIDTH), (REFERENCE_WIDTH, REFERENCE_WIDTH), (REFERENCE_WIDTH,)))  # fmt: skip
    with torch.inference_mode():
        times = [timed(torch.nn.functional.linear, x, w, b)[1] for _ in range(repeats + WARM_UP)]
    return float(np.median(times[WARM_UP:])) / 1e6


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--params", type=Path, default=None, help="JSON of chosen "
                        "configurations, {model: params} or a study's results.json (default: "
                        "the representative configurations)")  # fmt: skip
    parser.add_argument(
        "--repeats", type=at_least(1), default=300, help="forward passes timed per model"
    )
    parser.add_argument(
        "--seconds",
        type=number_at_least(MIN_SECONDS),
        default=60.0,
        help=f"length of the streamed episode (at least {MIN_SECONDS}: contact and one segment)",
    )
    parser.add_argument(
        "--no-trace", action="store_true", help="score with the module, not its trace"
    )
    parser.add_argument("--only", default=None, help="comma-separated configurations to run "
                        "(default: all)")  # fmt: skip
    parser.add_argument(
        "--episodes", type=at_least(1), default=3, help="episodes streamed per model"
    )
    args = parser.parse_args()
    try:
        configs = load_configs(args.params)
    except (OSError, ValueError) as error:
        parser.error(f"--params {args.params}: {error}")
    if args.only:
        unknown = sorted(set(args.only.split(",")) - configs.keys())
        if unknown:
            parser.error(
                f"--only {args.only}: no configuration {unknown}; expected of {sorted(configs)}"
            )
        configs = {k: configs[k] for k in args.only.split(",")}
    torch.set_num_threads(1)

    train = Dataset([stream_episode(i, CLASSES[i % 3]) for i in range(6)])
    pipe = Pipeline(channels="ft+rot", clean=False)
    X, y = pipe.fit_select(train)
    streams = [stream_episode(99 + i, "mounted", args.seconds) for i in range(args.episodes)]
    fixed = stream_episode(98, "mounted", REFERENCE_SECONDS).signals
    ref = [timed(pipe.transform_prefix, fixed, streams[0].channels, False)[1] for _ in range(50)]
    ref_ms = float(np.median(ref)) / 1e6
    torch_ms = reference_ms(args.repeats)
    print(f"input {X.shape[1]} x {X.shape[2]}; cycle {CYCLE_MS:.0f} ms; torch threads {torch.get_num_threads()}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")  # fmt: skip
    print(f"references (median cpu ms): ref = transform_prefix of a {REFERENCE_SECONDS:g} s stream "
          f"({len(fixed)} samples) {ref_ms:.3f}; tref = Linear({REFERENCE_WIDTH}, "
          f"{REFERENCE_WIDTH}) on 200 rows {torch_ms:.3f}")  # fmt: skip
    print(
        "times in ms; wall = elapsed, cpu = this thread's CPU time; goal judged on cpu p99 of update; "
        f"update {'through the module' if args.no_trace else 'through the trace'}"
    )
    header = (
        f"{'config':<20} {'params':>10} {'fwd p50':>8} {'fwd p99':>8} {'fwd wall99':>10} "
        f"{'f99/tref':>8} {'upd p50':>8} {'upd p99':>8} {'upd wall99':>10} {'p99/cycle':>9} "
        f"{'upd/ref':>7} {'seg p99':>8} {'s99/f50':>7}  goal"
    )
    print(header)
    for name, (model, params) in configs.items():
        clf = TimeSeriesClassifier(model, params, epochs=1, val_fraction=0.0, device="cpu").fit(
            X, y
        )
        art = Artifact(clf, pipe, SAMPLE_PERIOD)
        net = clf.model_
        x = torch.as_tensor(X[:1])
        lengths = torch.tensor([100])
        fwd_wall, fwd_cpu = [], []
        with torch.inference_mode():
            state = net.step(x[:, :100])[1] if net.incremental else None
            for r in range(args.repeats + WARM_UP):
                if net.incremental:
                    w, c = timed(net.step, x[:, 100:101], state)
                else:
                    w, c = timed(decide, net, x, lengths)
                if r >= WARM_UP:
                    fwd_wall.append(w)
                    fwd_cpu.append(c)
        scorer = OnlineScorer(art, streams[0].channels, trace=not args.no_trace)
        for s in streams[0].signals:  # untimed warm-up
            scorer.update(s)
            if scorer.k >= WARM_UP:
                break
        upd_wall, upd_cpu, seg_cpu = [], [], []
        for episode in streams:
            scorer.reset()
            for s in episode.signals:
                k = scorer.k
                w, c = timed(scorer.update, s)
                upd_wall.append(w)
                upd_cpu.append(c)
                if scorer.k > k:  # this sample completed a segment: the model ran
                    seg_cpu.append(c)
        f50, f99 = percentiles(fwd_cpu)
        u50, u99 = percentiles(upd_cpu)
        fw99, uw99, s99 = (percentiles(t)[1] for t in (fwd_wall, upd_wall, seg_cpu))
        ok = "met" if u99 <= 0.1 * CYCLE_MS else "MISSED"
        print(
            f"{name:<20} {clf.n_params_:>10,} {f50:>8.3f} {f99:>8.3f} {fw99:>10.3f} "
            f"{f99 / torch_ms:>8.2f} {u50:>8.3f} {u99:>8.3f} {uw99:>10.3f} {u99 / CYCLE_MS:>9.3f} "
            f"{u99 / ref_ms:>7.2f} {s99:>8.3f} {s99 / f50:>7.2f}  {ok}",
            flush=True,
        )


if __name__ == "__main__":
    main()
