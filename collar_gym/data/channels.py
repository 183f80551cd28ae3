"""Column names of the public collar dataset and the channel groups built on them."""

from __future__ import annotations

from collections.abc import Sequence

#: Columns of a per-episode CSV file, in the order of the public dataset's header.
COLUMNS: tuple[str, ...] = (
    "time",
    "x", "y", "z", "rotx", "roty", "rotz",
    "fx", "fy", "fz", "mx", "my", "mz",
    "vx", "vy", "vz", "vrotx", "vroty", "vrotz",
)  # fmt: skip

#: Signal channels of an :class:`~collar_gym.data.Episode`: every column but ``time``.
CHANNELS: tuple[str, ...] = COLUMNS[1:]

#: Force/torque channels in the sensor frame (N and N·m).
FT_CHANNELS: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz")

#: The screwing rotation angle: the tool turns about its own axis, which is the
#: robot's z axis during screwing, so the KUKA "A" angle (``rotz``, degrees) carries it.
ROTATION_CHANNEL = "rotz"

#: The pose (mm and degrees) and its velocities, in column order: a file without any
#: velocity column gets them derived from the pose.
POSE_CHANNELS: tuple[str, ...] = ("x", "y", "z", "rotx", "roty", "rotz")
VELOCITY_CHANNELS: tuple[str, ...] = ("vx", "vy", "vz", "vrotx", "vroty", "vrotz")

#: The pose's Euler angles (degrees). The controller reports each in (-180, 180], so a
#: turn past 180 jumps by 360 between two samples; the loader unwraps them.
ANGLE_CHANNELS: tuple[str, ...] = ("rotx", "roty", "rotz")

#: Named channel groups accepted wherever channels are selected.
CHANNEL_GROUPS: dict[str, tuple[str, ...]] = {
    "ft": FT_CHANNELS,
    "ft+rot": FT_CHANNELS + (ROTATION_CHANNEL,),
    "all": CHANNELS,
}

#: Units of each column, for axis labels and documentation.
UNITS: dict[str, str] = {
    "time": "s",
    **{c: "mm" for c in ("x", "y", "z")},
    **{c: "deg" for c in ("rotx", "roty", "rotz")},
    **{c: "N" for c in ("fx", "fy", "fz")},
    **{c: "N·m" for c in ("mx", "my", "mz")},
    **{c: "mm/s" for c in ("vx", "vy", "vz")},
    **{c: "deg/s" for c in ("vrotx", "vroty", "vrotz")},
}


def resolve_channels(
    spec: str | Sequence[str], available: Sequence[str] = CHANNELS
) -> tuple[str, ...]:
    """Turn a channel group name or a list of channel names into channel names.

    :param spec: ``"ft"``, ``"ft+rot"``, ``"all"``, or a sequence of channel names.
    :param available: the channels that may be chosen from, in their order.
    :return: the chosen channel names; a group keeps the group's order, a list its own.
    :raises ValueError: for an unknown group, an unknown or repeated name, or an empty list.
    """
    if isinstance(spec, str):
        if spec not in CHANNEL_GROUPS:
            raise ValueError(
                f"unknown channel group {spec!r}: expected one of {sorted(CHANNEL_GROUPS)} "
                "or a list of channel names"
            )
        names = CHANNEL_GROUPS[spec]
        if spec == "all":
            names = tuple(available)
    else:
        names = tuple(spec)
        if not names:
            raise ValueError("no channels selected: expected at least one channel name")
        if len(set(names)) != len(names):
            raise ValueError(f"channel list {list(names)} names a channel twice")
    missing = [n for n in names if n not in available]
    if missing:
        raise ValueError(f"channels {missing} are not in the data; available: {list(available)}")
    return names
