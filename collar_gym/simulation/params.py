"""Protocol and model parameters of the simulator, and one episode's variation.

:class:`SimParams` holds what is the same for every episode (the protocol, the controller,
the thread geometry, the outcome rule and the *distributions* of the per-episode factors);
:class:`Conditions` holds one episode's draw of those factors. Lengths are in metres and
angles in degrees unless a name says otherwise.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from collar_gym.data.value_checks import real_number

#: The longest protocol a :class:`SimParams` may describe, or an episode's hand-set
#: :class:`Conditions` run (s): an hour of 12 ms samples.
MAX_PROTOCOL_SECONDS = 3600.0
#: Parameters that may be negative (a position below the pin top, the work origin).
_SIGNED = ("thread_start", "work_origin")
#: Parameters that must be above zero (a speed, a step, a mass or a stiffness of 0 divides
#: by zero; a damage width of 0 too, and a torque limit of 0 leaves the drive no torque).
_POSITIVE = ("timestep", "approach_speed", "backspin_speed", "screw_speed", "pitch", "adm_mass",
             "adm_stiffness_axial", "damage_width_min", "torque_limit")  # fmt: skip
#: (low, high) pairs of a distribution's bounds (low may equal high: a fixed value).
_RANGES = (("clearance_min", "clearance_max"), ("damage_width_min", "damage_width_max"),
           ("seat_min", "seat_max"))  # fmt: skip
#: (low, high) pairs that must differ: the strip band ``strip_overlap - min_overlap`` divides.
_STRICT_RANGES = (("min_overlap", "strip_overlap"),)

#: Model geometry (m), as in the MJCF: height of the collar's bottom face above the pin top at
#: flange height ``qz = 0``, height of the crest geom's centre above that face, crest radius.
COLLAR_Z0 = 0.005
CREST_Z = 0.00175
CREST_RADIUS = 0.0002

#: The damage kinds a thread can carry (Conditions.damage_kind).
DAMAGE_KINDS: tuple[str, ...] = ("none", "debris", "damaged")
#: Conditions fields that hold several values: how many, and what they are.
_VECTORS = {
    "offset": (2, "x, y"),
    "tilt": (2, "x, y"),
    "ft_bias": (6, "fx, fy, fz, mx, my, mz"),
    "ft_drift": (6, "fx, fy, fz, mx, my, mz"),
}
#: Conditions fields that must be 0 or more: a negative one has no physical meaning (a
#: negative rotation, torque, clamp rate or ramp) and would run as something else.
_NON_NEGATIVE = ("clearance", "friction", "running_torque", "start_ramp", "damage_severity",
                 "cross_delay", "seat_angle", "clamp_rate", "grip_torque", "noise_scale")  # fmt: skip


def _finite_numbers(value: object, size: int) -> tuple[float, ...] | None:
    """``value`` as a tuple of ``size`` floats, or None when it is not ``size`` finite numbers.

    :param value: a sequence (tuple, list, array) or anything else.
    :param size: the number of values expected.
    """
    try:
        items = tuple(value)  # type: ignore[call-overload]
    except TypeError:  # not a sequence: a number, None
        return None
    if len(items) != size or not all(real_number(v) for v in items):
        return None
    return tuple(float(v) for v in items)


@dataclass(frozen=True)
class SimParams:
    """Everything that is the same for every episode. All fields are configurable.

    Protocol: approach, alignment under admittance control with a light axial preload, backspin
    until the thread start is detected from the signals, then screwing at ``screw_speed``
    through ``screw_angle``. From the lab's public control scripts (``shared/REFERENCE.md``):
    the 20 s alignment, the admittance gains, 300 deg at 10 deg/s. The project's assumptions:
    the approach speed, the preload, the backspin speed, limit and detector, the pause, the
    settling, the torque limit and the grip torque.
    """

    # --- integration -------------------------------------------------------------------
    #: Physics timestep (s); the control period is ``timestep * substeps``.
    timestep: float = 0.004
    #: Physics steps per 12 ms control cycle.
    substeps: int = 3

    # --- protocol ----------------------------------------------------------------------
    #: Approach speed towards the pin (m/s).
    approach_speed: float = 0.002
    #: Duration of the alignment ("adjust") phase after the approach (s); the lab used 20 s.
    alignment_duration: float = 20.0
    #: Light axial preload the trajectory asks for at the taught point (N); the z servo in
    #: series takes part of the offset, so about 8.5 N reaches the pin at the end of alignment.
    preload: float = 10.0
    #: Backspin (reverse) rotation speed (deg/s).
    backspin_speed: float = 30.0
    #: Backspin gives up after this rotation and screwing starts anyway (deg).
    backspin_max_angle: float = 400.0
    #: Backspin detection: the axial load must fall this far below its recent level (N).
    backspin_drop: float = 1.2
    #: Backspin detection: the recent level is the mean over this window (s).
    backspin_window: float = 0.5
    #: Pause between backspin and screwing (s).
    pause: float = 0.3
    #: Screwing speed (deg/s).
    screw_speed: float = 10.0
    #: Screwing angle (deg).
    screw_angle: float = 300.0
    #: Recording continues this long after the screwing command ends (s).
    settle: float = 1.0

    # --- admittance controller (lab values) ---------------------------------------------
    adm_mass: float = 20.0
    adm_damping_lateral: float = 200.0
    adm_stiffness_lateral: float = 2200.0
    adm_damping_axial: float = 400.0
    adm_stiffness_axial: float = 4400.0

    # --- thread geometry (#10-32 UNF) and drive ------------------------------------------
    #: Thread pitch (m): 32 threads per inch.
    pitch: float = 0.79375e-3
    #: Height of the pin's first thread crest, where the collar's thread start rests (m).
    thread_start: float = -3.0e-3
    #: Rotation over which a collar that does not mesh rides up the pin's start face (deg).
    start_face: float = 15.0
    #: Largest lateral offset of the collar axis at which the flanks still mesh (m).
    engage_offset: float = 0.3e-3
    #: Tilt above which the collar cannot enter the thread at all: it rides over (deg).
    engage_tilt: float = 4.0
    #: Tilt above which the collar enters the thread crossed and binds (deg).
    cross_tilt: float = 1.5
    #: Binding torque slope per degree of excess tilt and radian of rotation (N·m/(deg·rad)).
    cross_binding: float = 3.0
    #: Smallest flank overlap (fraction of nominal) that meshes; below it the collar rides over.
    min_overlap: float = 0.8
    #: Below this overlap the meshed thread strips after an engaged rotation proportional to
    #: ``(overlap - min_overlap) / (strip_overlap - min_overlap)`` times ``screw_angle``.
    strip_overlap: float = 0.93
    #: Nominal torque limit of the wrist drive (N·m); also the scale of thread damage.
    torque_limit: float = 1.5
    #: A crossed thread advances this much less per degree for each degree of excess tilt
    #: (the flanks climb instead of meshing), down to half the pitch.
    cross_advance_loss: float = 0.12

    # --- outcome rule -------------------------------------------------------------------
    #: The collar stopped when its final rotation lags the command by more than this (deg).
    stall_lag: float = 10.0
    #: A stopped collar is stuck (jammed) when the thread's bind at its final position is at
    #: least this fraction of the torque that reaches it; the same level dates ``jam_onset``.
    stuck_bind: float = 0.25
    #: Mounted when the collar advanced at least this far along the pin after engagement (m).
    min_advance: float = 0.35e-3

    # --- sensor ------------------------------------------------------------------------
    #: White noise of the F/T readings: force (N) and moment (N·m) standard deviations.
    noise_force: float = 0.15
    noise_moment: float = 0.004
    #: Pin location in the robot's work frame (mm), added to the reported pose.
    work_origin: tuple[float, float, float] = (712.4, -85.2, 301.7)
    #: Standard deviation of sample-time jitter (s); 0 keeps the exact 12 ms grid. The first
    #: sample stays at 0 s.
    time_jitter: float = 0.0

    # --- distributions of the per-episode factors (see Conditions.sample) ----------------
    offset_mean: float = 3.0e-3
    offset_std: float = 0.6e-3
    tilt_scale: float = 0.9
    clearance_min: float = 0.8e-3
    clearance_max: float = 2.5e-3
    fixture_std: float = 0.2e-3
    friction_mean: float = 0.2
    friction_std: float = 0.04
    running_torque: float = 0.12
    running_torque_spread: float = 0.6
    overlap_mean: float = 1.0
    overlap_std: float = 0.13
    start_ramp_scale: float = 17.0
    p_debris: float = 0.12
    p_damaged: float = 0.15
    #: Damage, and the start of a crossed thread's bind, lie anywhere in this much engaged
    #: rotation (deg), beyond the protocol's ``screw_angle``: some only after the recording.
    damage_range: float = 360.0
    severity_median: float = 0.9
    severity_spread: float = 0.45
    damage_width_min: float = 8.0
    damage_width_max: float = 90.0
    wedge_lift_std: float = 2.0
    wedge_bend_max: float = 0.35
    seat_min: float = 60.0
    seat_max: float = 420.0
    clamp_rate: float = 0.03
    clamp_rate_spread: float = 0.4
    grip_torque: float = 1.0
    grip_torque_spread: float = 0.45
    gain_std: float = 0.05
    torque_limit_std: float = 0.12
    bias_force: float = 0.5
    bias_moment: float = 0.02
    drift_force: float = 0.01
    drift_moment: float = 0.0003
    noise_scale_spread: float = 0.35

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "work_origin":
                numbers = _finite_numbers(value, 3)
                if numbers is None:
                    raise ValueError(
                        f"SimParams.work_origin={value!r}: expected three numbers (mm)"
                    )
                object.__setattr__(self, f.name, numbers)
            elif f.name == "substeps":
                if not real_number(value) or int(value) != value or value < 1:
                    raise ValueError(f"SimParams.substeps={value!r}: expected an integer >= 1")
                object.__setattr__(self, f.name, int(value))
            else:
                if not real_number(value):
                    raise ValueError(f"SimParams.{f.name}={value!r}: expected a finite number")
                if f.name not in _SIGNED and value < 0 or f.name in _POSITIVE and value <= 0:
                    bound = "above 0" if f.name in _POSITIVE else "0 or more"
                    raise ValueError(f"SimParams.{f.name}={value!r}: expected a number {bound}")
                # 20 and 20.0 are one setting, with one cache key (digest)
                object.__setattr__(self, f.name, float(value))
        for low, high in _RANGES:
            if getattr(self, low) > getattr(self, high):
                raise ValueError(f"SimParams.{low} > {high}: expected a range, low to high")
        for low, high in _STRICT_RANGES:
            if getattr(self, low) >= getattr(self, high):
                raise ValueError(f"SimParams.{low} >= {high}: expected {low} below {high}")
        if self.backspin_window < self.period * (1.0 - 1e-9):
            raise ValueError(
                f"SimParams.backspin_window={self.backspin_window!r}: expected at least one "
                f"sample period ({self.period:g} s), the detector's level is a mean over it"
            )
        for name in ("p_debris", "p_damaged"):
            if getattr(self, name) > 1:
                raise ValueError(f"SimParams.{name}={getattr(self, name)!r}: expected 0 to 1")
        if self.p_debris + self.p_damaged > 1:
            raise ValueError(
                "SimParams.p_debris + p_damaged > 1: expected probabilities of one draw"
            )
        if self.time_jitter >= self.period / 2:
            raise ValueError(
                f"SimParams.time_jitter={self.time_jitter!r}: expected less than half the period "
                f"({self.period / 2:g} s), or the samples would change order"
            )
        # the approach runs from clearance_max down to the taught point (nominal fixture)
        longest = self.longest_protocol(self.clearance_max)
        if longest > MAX_PROTOCOL_SECONDS:
            raise ValueError(
                f"SimParams: the protocol may run {longest:g} s (approach, alignment, backspin, "
                f"screwing, settling): expected at most {MAX_PROTOCOL_SECONDS:g} s"
            )

    def approach_heights(self, clearance: float, fixture_z: float = 0.0) -> tuple[float, float]:
        """Flange heights ``qz`` (m) where the approach starts and ends: ``clearance`` above the
        pin top, and the taught point (the thread start's rest height, lowered by the preload
        over the axial stiffness, plus the fixture's error ``fixture_z``). The approach runs
        ``clearance`` plus about 7.2 mm with the defaults."""
        z_rest = self.thread_start - 0.5 * self.pitch + CREST_RADIUS - CREST_Z - COLLAR_Z0
        z_start = clearance - COLLAR_Z0
        z_final = z_rest - self.preload / self.adm_stiffness_axial + fixture_z
        return z_start, z_final

    def longest_protocol(self, clearance: float, fixture_z: float = 0.0) -> float:
        """The longest an episode's recording runs (s): the approach from ``clearance`` to the
        taught point (see :meth:`approach_heights`), the alignment, a backspin to its limit,
        the pause, the screwing and the settling."""
        z_start, z_final = self.approach_heights(clearance, fixture_z)
        return (
            (z_start - z_final) / self.approach_speed + self.alignment_duration
            + self.backspin_max_angle / self.backspin_speed + self.pause
            + self.screw_angle / self.screw_speed + self.settle
        )  # fmt: skip

    @property
    def period(self) -> float:
        """The control (and sample) period in seconds."""
        return self.timestep * self.substeps

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def digest(self) -> str:
        """A short hash of every parameter, for cache keys."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass
class Conditions:
    """One episode's factors. Build by hand for a chosen case, or draw with :meth:`sample`.

    :param offset: lateral offset (x, y) of the collar axis from the pin axis at approach (m).
    :param tilt: tilt of the collar in the gripper about the x and y axes (deg).
    :param clearance: height of the collar above the pin top when the recording starts (m).
    :param fixture_z: error of the taught axial point (m); changes the preload.
    :param thread_phase: angle from the collar's thread start to the pin's, seen forward (deg).
    :param friction: sliding friction coefficient of the collar on the pin.
    :param running_torque: prevailing torque of the engaged thread (N·m).
    :param overlap: flank overlap of collar and pin threads, a fraction of nominal (tolerances).
    :param start_ramp: wear of the pin's thread start: the rotation over which the collar's
        start drops off it when turning backwards (deg); 0 is a sharp start (a clear click).
    :param damage_kind: ``none``, ``debris`` (a chip dragged along the thread: the bind rises,
        partly releases, comes back and passes) or ``damaged`` (a bind that rises and stays).
    :param damage_angle: engaged rotation at which the damage is met (deg).
    :param damage_severity: its peak torque as a fraction of the nominal torque limit
        ``SimParams.torque_limit``.
    :param damage_width: rotation over which the damage's bind rises (deg): slow or sudden.
    :param cross_delay: engaged rotation before a crossed thread starts to bind (deg).
    :param wedge_lift: axial force on the collar per N·m of bind (N/(N·m)); its sign says which
        flank the wedge loads (up or down the pin).
    :param wedge_bend: bending moment about the tilt axis per N·m of bind.
    :param seat_angle: engaged rotation after which the collar's face meets the structure
        (deg): the pin's protrusion (stack thickness), in degrees of thread.
    :param clamp_rate: rise of the tightening torque per degree turned after seating (N·m/deg).
    :param grip_torque: the gripper's friction torque on the collar (N·m): above it the
        collar stays while the gripper turns, and the wrist reads only the slip torque.
    :param gain: scale of the admittance stiffness and damping (controller variation).
    :param torque_limit: the drive's torque limit of this episode (N·m).
    :param ft_bias: F/T bias (fx, fy, fz N; mx, my, mz N·m).
    :param ft_drift: F/T drift per second, same units per s.
    :param noise_scale: this episode's sensor noise relative to ``SimParams.noise_force`` /
        ``noise_moment`` (cabling, electrical environment).
    :param seed: seed of the episode's sensor-noise stream.
    """

    offset: tuple[float, float] = (0.0, 0.0)
    tilt: tuple[float, float] = (0.0, 0.0)
    clearance: float = 1.5e-3
    fixture_z: float = 0.0
    thread_phase: float = 180.0
    friction: float = 0.2
    running_torque: float = 0.1
    overlap: float = 1.0
    start_ramp: float = 0.0
    damage_kind: str = "none"
    damage_angle: float = 0.0
    damage_severity: float = 0.0
    damage_width: float = 25.0
    cross_delay: float = 60.0
    wedge_lift: float = 3.0
    wedge_bend: float = 0.4
    seat_angle: float = 1000.0
    clamp_rate: float = 0.03
    grip_torque: float = 3.0
    gain: float = 1.0
    torque_limit: float = 1.5
    ft_bias: tuple[float, ...] = (0.0,) * 6
    ft_drift: tuple[float, ...] = (0.0,) * 6
    noise_scale: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.damage_kind not in DAMAGE_KINDS:
            raise ValueError(
                f"unknown damage_kind {self.damage_kind!r}: expected one of {DAMAGE_KINDS}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"Conditions.seed={self.seed!r}: expected an integer, 0 or more")
        if self.seed < 0:
            raise ValueError(f"Conditions.seed={self.seed!r}: expected an integer, 0 or more")
        self.seed = int(self.seed)  # plain Python numbers: to_dict() is JSON (Episode.meta)
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _VECTORS:
                size, names = _VECTORS[f.name]
                numbers = _finite_numbers(value, size)
                if numbers is None:
                    raise ValueError(
                        f"Conditions.{f.name}={value!r}: expected {size} finite numbers ({names})"
                    )
                setattr(self, f.name, numbers)
            elif f.name not in ("damage_kind", "seed") and not real_number(value):
                raise ValueError(f"Conditions.{f.name}={value!r}: expected a finite number")
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0:
                raise ValueError(f"Conditions.{name}={getattr(self, name)!r}: expected 0 or more")
        for name in ("torque_limit", "gain", "damage_width"):
            if getattr(self, name) <= 0:
                raise ValueError(f"Conditions.{name}={getattr(self, name)!r}: expected above 0")
        for f in fields(self):  # checked: now plain floats (the errors show the value given)
            if f.name not in _VECTORS and f.name not in ("damage_kind", "seed"):
                setattr(self, f.name, float(getattr(self, f.name)))

    @property
    def tilt_angle(self) -> float:
        """The tilt's magnitude (deg)."""
        return math.hypot(*self.tilt)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable values (for Episode.meta)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Conditions:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    @classmethod
    def sample(cls, rng: np.random.Generator, params: SimParams | None = None) -> Conditions:
        """Draw one episode's factors from the distributions in ``params``.

        ==================  ==========================================================
        factor              distribution (defaults)
        ==================  ==========================================================
        offset              radius N(3.0, 0.6) mm (>= 0), direction uniform
        tilt                magnitude half-normal, scale 0.9 deg; direction uniform
        clearance           U(0.8, 2.5) mm above the pin top at the recording start
        fixture_z           N(0, 0.2) mm
        thread_phase        U(0, 360) deg
        friction            N(0.2, 0.04), clipped to [0.05, 0.5]
        running_torque      log-normal, median 0.12 N·m, sigma 0.6 (collar lots)
        overlap             N(1.0, 0.13) (thread tolerances of collar and pin)
        start_ramp          exponential, mean 17 deg (worn thread starts)
        damage_kind         debris 12 %, damaged 15 %, none otherwise
        damage_angle        U(0, damage_range = 360) deg of engaged rotation
        damage_severity     log-normal, median 0.9, sigma 0.45 (x torque limit)
        damage_width        U(8, 90) deg
        cross_delay         U(0, damage_range) deg
        wedge_lift          N(0, 2) N per N·m of bind
        wedge_bend          U(0, 0.35)
        seat_angle          U(60, 420) deg of engaged rotation
        clamp_rate          log-normal, median 0.03 N·m/deg, sigma 0.4
        grip_torque         log-normal, median 1.0 N·m, sigma 0.45
        gain                N(1, 0.05)
        torque_limit        1.5 N·m x N(1, 0.12)
        ft_bias             N(0, 0.5 N) forces, N(0, 0.02 N·m) moments
        ft_drift            N(0, 0.01 N/s) forces, N(0, 0.0003 N·m/s) moments
        noise_scale         log-normal, median 1, sigma 0.35
        ==================  ==========================================================
        """
        p = params or SimParams()
        radius = max(0.0, rng.normal(p.offset_mean, p.offset_std))
        a_off = rng.uniform(0.0, 2 * math.pi)
        tilt = abs(rng.normal(0.0, p.tilt_scale))
        a_tilt = rng.uniform(0.0, 2 * math.pi)
        u = rng.uniform()
        kind = "debris" if u < p.p_debris else "damaged" if u < p.p_debris + p.p_damaged else "none"
        bias = np.concatenate([rng.normal(0, p.bias_force, 3), rng.normal(0, p.bias_moment, 3)])
        drift = np.concatenate([rng.normal(0, p.drift_force, 3), rng.normal(0, p.drift_moment, 3)])
        return cls(
            offset=(radius * math.cos(a_off), radius * math.sin(a_off)),
            tilt=(tilt * math.cos(a_tilt), tilt * math.sin(a_tilt)),
            clearance=float(rng.uniform(p.clearance_min, p.clearance_max)),
            fixture_z=float(rng.normal(0.0, p.fixture_std)),
            thread_phase=float(rng.uniform(0.0, 360.0)),
            friction=float(np.clip(rng.normal(p.friction_mean, p.friction_std), 0.05, 0.5)),
            running_torque=float(
                p.running_torque * math.exp(rng.normal(0, p.running_torque_spread))
            ),
            overlap=float(rng.normal(p.overlap_mean, p.overlap_std)),
            start_ramp=float(rng.exponential(p.start_ramp_scale)),
            damage_kind=kind,
            damage_angle=float(rng.uniform(0.0, p.damage_range)),
            damage_severity=float(p.severity_median * math.exp(rng.normal(0, p.severity_spread))),
            damage_width=float(rng.uniform(p.damage_width_min, p.damage_width_max)),
            cross_delay=float(rng.uniform(0.0, p.damage_range)),
            wedge_lift=float(rng.normal(0.0, p.wedge_lift_std)),
            wedge_bend=float(rng.uniform(0.0, p.wedge_bend_max)),
            seat_angle=float(rng.uniform(p.seat_min, p.seat_max)),
            clamp_rate=float(p.clamp_rate * math.exp(rng.normal(0, p.clamp_rate_spread))),
            grip_torque=float(p.grip_torque * math.exp(rng.normal(0, p.grip_torque_spread))),
            gain=float(rng.normal(1.0, p.gain_std)),
            torque_limit=float(p.torque_limit * rng.normal(1.0, p.torque_limit_std)),
            ft_bias=tuple(float(v) for v in bias),
            ft_drift=tuple(float(v) for v in drift),
            noise_scale=float(math.exp(rng.normal(0.0, p.noise_scale_spread))),
            seed=int(rng.integers(2**31)),
        )
