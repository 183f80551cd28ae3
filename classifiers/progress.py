"""Progress lines of a long run: trials done, elapsed and remaining time."""

from __future__ import annotations


def format_seconds(seconds: float) -> str:
    """``3725`` -> ``1 h 02 min``; ``95`` -> ``1 min 35 s``."""
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"


def progress_line(done: int, total: int, at_start: int, elapsed: float) -> str:
    """``12/30 trials (40 %), elapsed 3 min 10 s, remaining about 4 min 45 s``.

    The remaining time extrapolates the rate of the trials finished during this run
    (trials already in the storage when it started are not counted in the rate).
    """
    text = f"progress: {done}/{total} trials ({100 * done / max(total, 1):.0f} %), elapsed {format_seconds(elapsed)}"
    new = done - at_start
    if done >= total:
        return text + ", searches done"
    if new <= 0:
        return text + ", remaining: known after the first trial"
    return text + f", remaining about {format_seconds(elapsed / new * (total - done))}"
