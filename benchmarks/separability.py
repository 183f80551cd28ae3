"""How far one number gives a jam away: ROC AUC of per-episode summary statistics of single
force/torque channels for "jammed" against the rest, and when jams start.

    python benchmarks/separability.py [DATASET_FOLDER] [--channels fx,fy,fz,mx,my,mz]

Without a folder it reads the default data (``$COLLAR_GYM_DATA``, else the simulated default).
For each channel and statistic (peak |x|, mean, standard deviation, mean of the last second)
it prints the AUC, folded to max(AUC, 1 - AUC) because a statistic that is *lower* for jams
separates them just as well. A benchmark on which one of these is near 1 cannot tell a good
early-failure detector from a poor one (issue 9 asks for all of them at most 0.85: the
largest is printed as met or missed).

Where episodes carry ``events["jam_onset"]`` and phase labels, it also prints the quartiles
of the jam onsets as a fraction of the screwing phase (0 = its start, 1 = its end).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
from arguments import goal, load_data, parser_for  # beside this script
from sklearn.metrics import roc_auc_score

from collar_gym.data import CHANNELS, PHASES, Dataset, Outcome
from collar_gym.sources import describe_source

#: Per-episode summary statistics of one channel (x: the channel, n_last: samples in 1 s).
STATISTICS: dict[str, Callable[[np.ndarray, int], float]] = {
    "peak |x|": lambda x, n: float(np.max(np.abs(x))),
    "mean": lambda x, n: float(np.mean(x)),
    "std": lambda x, n: float(np.std(x)),
    "mean last 1 s": lambda x, n: float(np.mean(x[-n:])),
}


def separability(dataset: Dataset, channels: list[str]) -> dict[str, dict[str, float]]:
    """Folded ROC AUC of each statistic of each channel, jammed (positive) against the rest.

    :return: ``{channel: {statistic: auc}}``.
    """
    jammed = np.array([e.outcome is Outcome.JAMMED for e in dataset])
    if jammed.all() or not jammed.any():
        raise ValueError("the dataset needs both jammed and other episodes")
    table: dict[str, dict[str, float]] = {}
    for channel in channels:
        table[channel] = {}
        for name, stat in STATISTICS.items():
            values = np.array(
                [stat(e.channel(channel), max(1, round(1.0 / e.period))) for e in dataset]
            )
            auc = float(roc_auc_score(jammed, values))
            table[channel][name] = max(auc, 1.0 - auc)
    return table


def onset_fractions(dataset: Dataset) -> np.ndarray:
    """Jam onsets as a fraction of the screwing phase, for jammed episodes that record both."""
    screwing = PHASES.index("screwing")
    out = []
    for e in dataset:
        onset = e.events.get("jam_onset")
        if e.outcome is not Outcome.JAMMED or onset is None or e.phases is None:
            continue
        t = e.time[e.phases == screwing]
        if len(t) == 0:
            continue
        screw_end = e.meta.get("protocol", {}).get("screwing_end", t[-1])
        out.append((onset - t[0]) / (screw_end - t[0]))
    return np.asarray(out)


def main(argv: list[str] | None = None) -> int:
    parser = parser_for(__doc__)
    parser.add_argument("folder", nargs="?", help="a dataset folder (default: the default data)")
    parser.add_argument(
        "--channels", default="fx,fy,fz,mx,my,mz", help="comma-separated F/T channels"
    )
    args = parser.parse_args(argv)
    channels = args.channels.split(",")
    unknown = [c for c in channels if c not in CHANNELS]
    if unknown:
        parser.error(f"--channels {args.channels}: unknown {unknown}; expected of {list(CHANNELS)}")
    dataset = load_data(parser, "folder", args.folder)
    print(f"data: {describe_source(args.folder)}")
    table = separability(dataset, channels)
    names = list(STATISTICS)
    print(f"{dataset}: folded ROC AUC, jammed vs rest (1.0 = one number separates them)")
    print(f"{'channel':8}" + "".join(f"{n:>15}" for n in names))
    for channel, row in table.items():
        print(f"{channel:8}" + "".join(f"{row[n]:15.3f}" for n in names))
    worst = max((auc, ch, n) for ch, row in table.items() for n, auc in row.items())
    print(f"largest: {worst[0]:.3f} ({worst[2]} of {worst[1]})")
    print(goal("the largest folded AUC (issue 9)", worst[0], "<=", 0.85))
    fractions = onset_fractions(dataset)
    if len(fractions):
        q1, q2, q3 = np.quantile(fractions, [0.25, 0.5, 0.75])
        print(
            f"jam onsets ({len(fractions)} jams) as a fraction of the screwing phase: "
            f"quartiles {q1:.2f} / {q2:.2f} / {q3:.2f}, interquartile range {q3 - q1:.2f}; "
            f"range {fractions.min():.2f}..{fractions.max():.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
