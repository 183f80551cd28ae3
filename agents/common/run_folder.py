"""One run, one folder: what a command does with the output folder it is given.

A run's report, results, models and figures are true only together, so a command never
writes over part of another run. A folder that holds an earlier run of the same command
(its :data:`MARKER`, or, from before the marker, the files :data:`LEGACY` names) is replaced
whole, and the command says so; any other folder that is not empty is refused, with what it
holds. The marker, written first, records the command, its settings and when it started,
so a folder that a run left half-written is recognised too.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import collar_gym

#: The file that marks a folder as one run's, written before anything else.
MARKER = "collar-screw-run.json"
#: Files that mark a run folder written before the marker existed, by command.
LEGACY: dict[str, tuple[str, ...]] = {
    "demo": ("results.json", "report.md"),
    "benchmark": ("results.json", "report.md"),
    "agents evaluate": ("results.json", "report.md"),
    "agents train-rl": ("rl.json", "model.zip"),
}


def _earlier_run(out: Path, command: str) -> str | None:
    """What ``out`` holds of an earlier run of ``command`` (None: no run of it)."""
    marker = out / MARKER
    if marker.is_file():
        try:
            run = json.loads(marker.read_text())
        except (OSError, ValueError) as error:
            raise FileExistsError(
                f"{marker}: unreadable run marker ({error}); remove the folder or choose another"
            ) from None
        if run.get("command") != command:
            raise FileExistsError(
                f"{out} holds a '{run.get('command')}' run ({marker}), not a '{command}' one: "
                "choose another folder"
            )
        return f"the {command} run started {run.get('started', '(no time recorded)')}"
    legacy = LEGACY.get(command, ())
    if legacy and all((out / name).is_file() for name in legacy):
        return f"an earlier run ({', '.join(legacy)})"
    return None


def check_out(out: str | Path, command: str) -> str | None:
    """Whether ``out`` may take a new run of ``command``, touching nothing.

    :param out: the output folder.
    :param command: the command's name, as the marker records it (a key of :data:`LEGACY`).
    :return: the earlier run a new one would replace (None: nothing to replace).
    :raises FileExistsError: ``out``, or a folder above it, is a file; ``out`` holds another
        command's run, or is a folder that is not empty and holds no run of ``command`` (the
        error names what it holds).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} is a file: the output of '{command}' is a folder")
    above = next((p for p in out.parents if p.exists()), None)
    if above is not None and not above.is_dir():
        raise FileExistsError(f"{above} is a file: {out} cannot be made a folder below it")
    if not (out.is_dir() and any(out.iterdir())):
        return None
    earlier = _earlier_run(out, command)
    if earlier is None:
        names = sorted(p.name for p in out.iterdir())
        shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
        raise FileExistsError(
            f"{out} is not empty ({shown}) and holds no '{command}' run: choose an empty "
            "or new folder"
        )
    return earlier


def refuse_inside_run(out: str | Path) -> None:
    """Refuse an output folder inside another run's folder (the demo's ``rl/``): a command
    run there would replace a part of that run and leave its report describing files that
    are gone. The commands call it for the user's ``--out``; a run may nest its own (the
    demo's ``pin_level/`` benchmark).

    :raises FileExistsError: naming the enclosing run's marker.
    """
    out = Path(out).absolute()
    owner = next((p for p in out.parents if (p / MARKER).is_file()), None)
    if owner is not None:
        raise FileExistsError(
            f"{out} lies inside the run in {owner} ({owner / MARKER}): choose a folder outside it"
        )


def start_run(
    out: str | Path,
    command: str,
    settings: dict[str, Any],
    progress: Callable[[str], None] = print,
) -> Path:
    """Make ``out`` the folder of a new run of ``command`` and record its settings there.

    :param out: the output folder (created when absent).
    :param command: the command's name, as the marker records it (a key of :data:`LEGACY`).
    :param settings: the run's arguments, saved in the marker (JSON: others as text).
    :param progress: receives the line that says an earlier run is replaced.
    :return: ``out`` as a ``Path``.
    :raises FileExistsError: as :func:`check_out`.
    """
    out = Path(out)
    earlier = check_out(out, command)
    if earlier is not None:
        progress(f"{out}: replacing {earlier}")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    run = {
        "command": command,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "collar_gym": collar_gym.__version__,
        "settings": settings,
    }
    (out / MARKER).write_text(json.dumps(run, indent=2, default=str) + "\n")
    return out
