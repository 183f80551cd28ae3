"""The thread model: how the pin's thread carries and resists the collar.

MuJoCo has no helical contact, so the thread is modelled from the relative pose of collar
and pin and handed back to MuJoCo, which integrates it:

* **Axial load.** The collar's thread start (the ``crest`` geom on the collar axis) rests on
  the pin's thread flank, a mocap plate (``thread_flank``) whose height ``s`` is set each
  control cycle from the collar's rotation ``theta``. The load between them is an ordinary
  MuJoCo contact (frictionless: thread friction is in the torque below), so the axial force
  and the collar's motion are simulated and read by the wrist sensor. Before engagement the
  collar's start slides on the pin's first crest, a saw tooth of one pitch per turn:
  ``psi = theta - theta_face (mod 360 deg)`` is the angle past the pin's thread-start face
  and the flank falls one pitch per turn of ``psi``.
  Turning backwards across the face the collar's start drops off it, one pitch at once (the
  "click" backspin looks for: the collar falls under the preload, the axial load dips), or
  over ``start_ramp`` degrees on a worn start (a slow slide the detector may miss);
  turning forwards it meets the face, where it either *engages* or rides over it (lifted by
  one pitch over ``start_face`` degrees).
* **Engagement** happens at a forward face crossing when the flanks can mesh: the collar's
  axis is within ``engage_offset`` of the pin's at the thread start, its tilt is below
  ``engage_tilt``, the thread tolerances leave at least ``min_overlap`` of flank overlap, and
  the collar is down on the flank. From then on the flank follows the helix
  ``s = s_e - pitch * (theta - theta_e) / 360 deg``: the collar advances one pitch per turn.
  A collar engaged with a tilt above ``cross_tilt`` is cross-threaded: its flanks climb
  rather than mesh, so it advances ``cross_advance_loss`` less per degree and per degree of
  excess tilt (at least half the pitch per turn). With a flank overlap
  below ``strip_overlap`` the thread strips after an engaged rotation that shrinks with the
  overlap: the flank then stays at its height and the collar turns without advancing, against
  0.6 times the prevailing torque (the stripped flanks still rub).
* **Thread torque** about the pin axis (applied to the collar through ``xfrc_applied``), as a
  function of the engaged rotation ``phi = theta - theta_e``: the collar's prevailing torque
  (reached over the first 60 deg), a cross-threading bind growing linearly with ``phi`` after
  ``cross_delay`` at a slope proportional to the excess tilt, and thread damage met at
  ``damage_angle``, rising over ``damage_width`` (debris: a chip dragged along the thread, the
  bind rises, releases to about a quarter, comes back to its peak and passes; damaged
  thread: a bind that rises and stays). Binding also wedges the collar: an axial force of
  ``wedge_lift`` N per N·m of bind (up or down the pin: which flank the wedge loads) and a
  bending moment of ``wedge_bend`` times the bind about the tilt axis (the seating clamp below
  bends a tilted collar the same way: it seats on one edge first).
* **Seating**: once the collar's face rests on the structure (a MuJoCo contact; the simulator
  reports it with :meth:`Thread.seat`), each further degree tightens the joint: the torque
  rises by ``clamp_rate`` N·m per degree, steeply, so a good mount can end with the drive
  stalled or the collar slipping in the gripper. The clamp load itself is internal to pin,
  structure and collar, so the wrist sees its torque, not its force.

These torques depend on position, not on velocity, so the drive stalls (or the grip slips) at
a definite angle when they exceed what reaches the collar, and holding them over one 12 ms
cycle is stable with the joints' damping (the control cycle sets them; MuJoCo integrates the
physics steps in between, implicitly damped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from collar_gym.simulation.params import CREST_RADIUS, Conditions, SimParams

__all__ = ["CREST_RADIUS", "TWO_PI", "Thread", "ThreadOutput"]

TWO_PI = 2.0 * math.pi


@dataclass
class ThreadOutput:
    """What the thread asks of MuJoCo for the next control cycle."""

    flank_height: float
    torque: float
    lift: float
    bend: float


class Thread:
    """State and laws of one episode's thread.

    :param params: the simulator's parameters.
    :param conditions: this episode's factors (thread phase, tolerances, damage...).
    """

    def __init__(self, params: SimParams, conditions: Conditions) -> None:
        self.p = params
        self.c = conditions
        self.pitch = params.pitch
        self.face = math.radians(params.start_face)
        # the forward angle from the collar's start to the pin's face at theta = 0
        self.theta_face = math.radians(conditions.thread_phase) - TWO_PI
        self.engaged = False
        self.crossed = False
        self.theta_e = math.nan
        self.height_e = math.nan
        self.crossings = self._crossings(0.0)
        self.last_forward = False
        tilt = conditions.tilt_angle
        excess = max(0.0, tilt - params.cross_tilt)
        self.bind_slope = params.cross_binding * excess
        self.advance = max(0.5, 1.0 - params.cross_advance_loss * excess)
        self.meshable = tilt < params.engage_tilt and conditions.overlap >= params.min_overlap
        self.ramp = math.radians(conditions.start_ramp)
        band = (conditions.overlap - params.min_overlap) / (
            params.strip_overlap - params.min_overlap
        )
        self.strip_at = math.radians(params.screw_angle) * band if band < 1.0 else math.inf
        self.stripped = False
        self.height_s = math.nan
        self.seated = False
        self.phi_seat = math.nan
        self.height = self.free_height(0.0)

    def _crossings(self, theta: float) -> int:
        return math.floor((theta - self.theta_face) / TWO_PI)

    def free_height(self, theta: float) -> float:
        """Flank height under the collar's start before engagement (saw tooth)."""
        psi = (theta - self.theta_face) % TWO_PI
        top = self.p.thread_start
        if self.last_forward and psi < self.face:
            return top - self.pitch + self.pitch * psi / self.face
        height = top - self.pitch * psi / TWO_PI
        if self.ramp > 0.0 and psi > TWO_PI - self.ramp:  # the worn start's slope
            height = max(height, top - self.pitch * (TWO_PI - psi) / self.ramp)
        return height

    def update(self, theta: float, crest_offset: float, crest_gap: float) -> ThreadOutput:
        """Advance the thread state to the collar's current pose.

        :param theta: the collar's rotation about the pin axis (rad, screwing positive).
        :param crest_offset: lateral distance of the collar's thread start from the pin axis (m).
        :param crest_gap: height of the crest above the flank (m); about 0 when resting on it.
        """
        if not self.engaged:
            crossings = self._crossings(theta)
            if crossings != self.crossings:
                self.last_forward = crossings > self.crossings
            if crossings > self.crossings and self.meshable:
                if crest_offset < self.p.engage_offset and crest_gap < 0.3e-3:
                    self.engaged = True
                    self.crossed = self.bind_slope > 0.0
                    self.theta_e = self.theta_face + TWO_PI * crossings
                    self.height_e = self.height  # the flank carries on from where it is
            self.crossings = crossings
        if not self.engaged:
            self.height = self.free_height(theta)
            return ThreadOutput(self.height, 0.0, 0.0, 0.0)
        phi = theta - self.theta_e
        if phi > self.strip_at:
            if not self.stripped:
                self.stripped = True
                self.height_s = self.height_e - self.pitch * self.strip_at / TWO_PI
            self.height = self.height_s
            return ThreadOutput(self.height_s, 0.6 * self.c.running_torque, 0.0, 0.0)
        height = self.height = self.height_e - self.pitch * self.advance * phi / TWO_PI
        running = self.c.running_torque * min(1.0, max(0.0, phi) / math.radians(60.0))
        bind = self.binding(phi)
        clamp = self.clamp(phi)
        # a loaded thread bends a tilted or crossed collar about its tilt axis: the wedge, and
        # a crooked collar seating on one edge first
        bend = self.c.wedge_bend * (bind + clamp)
        return ThreadOutput(height, running + bind + clamp, self.c.wedge_lift * bind, bend)

    def seat(self, theta: float) -> None:
        """The collar's face has met the structure at rotation ``theta`` (rad)."""
        if self.engaged and not self.seated:
            self.seated = True
            self.phi_seat = theta - self.theta_e

    def clamp(self, phi: float) -> float:
        """Tightening torque at engaged rotation ``phi`` (rad) of a seated collar, in N·m."""
        if not self.seated:
            return 0.0
        return self.c.clamp_rate * math.degrees(max(0.0, phi - self.phi_seat))

    def binding(self, phi: float) -> float:
        """Torque beyond the prevailing torque at engaged rotation ``phi`` (rad), in N·m.

        The law itself: it ignores a strip (:meth:`update` applies no bind once stripped), so
        the outcome's ``bind_nm`` and ``jam_onset`` can report a bind on a stripped collar.
        """
        bind = 0.0
        if self.bind_slope > 0.0:
            bind += self.bind_slope * max(0.0, phi - math.radians(self.c.cross_delay))
        kind = self.c.damage_kind
        if kind != "none":
            peak = self.c.damage_severity * self.p.torque_limit
            x = math.degrees(phi) - self.c.damage_angle
            if kind == "debris":  # two humps two widths apart: rise, release, return, pass
                u = x / (0.5 * self.c.damage_width)
                bind += peak * (0.75 * math.exp(-0.5 * u * u) + math.exp(-0.5 * (u - 4.0) ** 2))
            elif x > 0.0:
                u = min(1.0, x / self.c.damage_width)
                bind += peak * u * u * (3.0 - 2.0 * u)
        return bind
