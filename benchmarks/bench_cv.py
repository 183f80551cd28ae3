"""Overhead of one k-fold cross-validation: its wall time over its summed pure training time.

Pure training time is the time inside ``TimeSeriesClassifier.fit`` (the treatment's SMOTE
and the epochs); the rest of the wall time is the cross-validation's own work:
pre-processing fitted per fold (synchronisation, outlier cleaning, PAA, normalisation),
the splits and the scoring. Both come from the same run.

    python benchmarks/bench_cv.py [--data PATH] [--model cnn] [--folds 10]
"""

from __future__ import annotations

import time

import torch
from arguments import at_least, load_data, parser_for  # beside this script

from classifiers.cv import RunSpec, cross_validate
from classifiers.models import MODELS
from classifiers.study import INPUT_SETS
from classifiers.treatments import TREATMENTS
from collar_gym.sources import describe_source


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument(
        "--data", default=None, help="dataset folder (default: the embedded default dataset)"
    )
    parser.add_argument("--model", choices=tuple(MODELS), default="cnn", help="the model")
    parser.add_argument(
        "--treatment", choices=TREATMENTS, default="balanced", help="the class-imbalance treatment"
    )
    parser.add_argument("--inputs", choices=INPUT_SETS, default="ft", help="the channel group")
    parser.add_argument("--folds", type=at_least(2), default=10, help="cross-validation folds")
    parser.add_argument("--epochs", type=at_least(1), default=10, help="most epochs per fold")
    parser.add_argument("--segments", type=at_least(1), default=50, help="PAA segments")
    parser.add_argument("--threads", type=at_least(1), default=torch.get_num_threads(),
                        help="torch threads (torch's own number here)")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    start = time.perf_counter()
    dataset = load_data(parser, "--data", args.data)
    train, _ = dataset.train_test_split()
    print(
        f"data: {describe_source(args.data)}: {len(dataset)} episodes "
        f"({time.perf_counter() - start:.1f}s to load); training part {len(train)}"
    )
    spec = RunSpec(
        args.model, args.treatment, args.inputs, {}, args.epochs, {"segments": args.segments}
    )
    result = cross_validate(
        train,
        spec,
        args.folds,
        on_fold=lambda i, m: print(
            f"fold {i}: mounted precision {m['mounted_precision']:.3f}", flush=True
        ),
    )
    trained = sum(result.train_seconds)
    print(
        f"{args.folds}-fold cross-validation of {args.model}/{args.treatment}/{args.inputs} "
        f"({args.epochs} epochs max, {args.segments} segments, {args.threads} threads):"
    )
    print(f"  wall time            {result.wall_seconds:8.2f} s")
    print(f"  pure training time   {trained:8.2f} s  (sum over folds of estimator.fit)")
    print(
        f"  overhead ratio       {result.wall_seconds / trained:8.3f}  (wall / training; 1.0 = no overhead)"
    )
    print(
        f"  time outside fit     {result.wall_seconds - trained:8.2f} s per CV, {(result.wall_seconds - trained) / args.folds:.2f} s per fold"
    )


if __name__ == "__main__":
    main()
