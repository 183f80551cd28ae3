"""The MuJoCo simulation of one screwing attempt, run whole or sample by sample.

Each 12 ms control cycle (the robot's RSI cycle) the simulator

1. reads the wrist force/torque sensor from MuJoCo, adds the episode's bias, drift and noise,
   and records the sample (pose, F/T, velocities);
2. runs the protocol's state machine (approach and alignment, backspin with thread-start
   detection *from that measured signal*, pause, screwing, settle);
3. runs the admittance controller ``M a + B v + K x = F`` on the measured force (lab gains,
   scaled by the episode's gain factor) and sends ``reference + x`` to the joint servos;
4. updates the thread model (:mod:`collar_gym.simulation.thread`) from the collar's pose;
5. advances MuJoCo by ``substeps`` physics steps (``mj_step(..., nstep)``).

The outcome is read off the final state (:meth:`LiveEpisode.outcome_rule`).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import mujoco
import numpy as np

from collar_gym.data import CHANNELS, PHASES, Episode, Outcome
from collar_gym.simulation.params import (
    COLLAR_Z0,
    CREST_RADIUS,
    CREST_Z,
    MAX_PROTOCOL_SECONDS,
    Conditions,
    SimParams,
)
from collar_gym.simulation.thread import Thread

#: Bumped whenever a change alters simulated episodes (part of the default data's cache key).
SIM_VERSION = "3"
#: The MJCF model shipped with the package.
MODEL_PATH = Path(__file__).with_name("assets") / "collar_pin.xml"

#: Height of the collar's bottom face above the pin top at flange height ``qz = 0`` (m).
_COLLAR_Z0 = COLLAR_Z0
#: Height of the crest geom's centre above the collar's bottom face (m).
_CREST_Z = CREST_Z
_ALIGN, _BACKSPIN, _SCREW = range(3)


def load_model(params: SimParams | None = None) -> mujoco.MjModel:
    """The shipped MJCF model with the timestep of ``params``."""
    params = params or SimParams()
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.opt.timestep = params.timestep
    return model


def _check_protocol(c: Conditions, z_start: float, z_final: float, longest: float) -> None:
    """Refuse conditions the protocol cannot run: a hand-set clearance or fixture error far
    beyond the drawn ones (:class:`SimParams` caps its protocol at the nominal fixture).

    :param c: the episode's conditions.
    :param z_start: the flange height where the approach starts (m).
    :param z_final: the taught point's (m).
    :param longest: the longest the recording runs (s), :meth:`SimParams.longest_protocol`.
    :raises ValueError: when the taught point lies above the approach's start (the approach
        would run upwards and cut the alignment short), or the recording would run longer
        than :data:`~collar_gym.simulation.params.MAX_PROTOCOL_SECONDS`.
    """
    where = f"Conditions.clearance={c.clearance!r}, fixture_z={c.fixture_z!r}"
    if z_final > z_start:
        highest = c.fixture_z - (z_final - z_start)
        raise ValueError(
            f"{where}: the taught point lies above the approach's start: expected fixture_z "
            f"at most {highest:g} m with this clearance"
        )
    if longest > MAX_PROTOCOL_SECONDS:
        raise ValueError(
            f"{where}: the protocol would run {longest:g} s (approach, alignment, backspin, "
            f"screwing, settling): expected at most {MAX_PROTOCOL_SECONDS:g} s"
        )


class Simulator:
    """Simulates screwing attempts with one set of parameters.

    :param params: protocol and model parameters (defaults: :class:`SimParams`, the lab's
        published values where known, the project's assumptions elsewhere).
    """

    def __init__(self, params: SimParams | None = None) -> None:
        self.params = params or SimParams()
        if abs(self.params.period - 0.012) > 1e-9:
            raise ValueError(
                f"timestep x substeps must be the 12 ms RSI cycle, got {self.params.period:g} s"
            )
        self.model = load_model(self.params)

    def start(self, conditions: Conditions, episode_id: str = "sim") -> LiveEpisode:
        """Begin one episode, to be advanced sample by sample with :meth:`LiveEpisode.step`."""
        return LiveEpisode(self, conditions, episode_id)

    def run(self, conditions: Conditions, episode_id: str = "sim") -> Episode:
        """Simulate one whole episode."""
        return self.start(conditions, episode_id).finish()


class LiveEpisode:
    """One episode in progress. ``step()`` returns the next sample, ``finish()`` the episode.

    :param simulator: the simulator it belongs to (model and parameters).
    :param conditions: the episode's factors.
    :param episode_id: the id of the resulting :class:`~collar_gym.data.Episode`.
    """

    def __init__(self, simulator: Simulator, conditions: Conditions, episode_id: str) -> None:
        p = self.params = simulator.params
        self.conditions = c = conditions
        self.id = episode_id
        self._base_model = simulator.model  # shared by renderers: same visuals
        m = self.model = copy.copy(simulator.model)  # per-episode settings stay local
        self.data = d = mujoco.MjData(m)
        self._ids(m)
        self._bind_views()
        self.thread = Thread(p, c)

        # this episode's physical factors
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.radians([c.tilt[0], c.tilt[1], 0.0]), "xyz")
        m.body_quat[self._collar] = quat
        m.actuator_forcerange[self._wrist_act] = (-c.torque_limit, c.torque_limit)
        m.dof_frictionloss[self._grip_dof] = c.grip_torque
        self.capacity = min(c.grip_torque, c.torque_limit)  # the most that reaches the collar
        for g in self._contact_geoms:
            m.geom_friction[g, 0] = c.friction
        tilt = c.tilt_angle
        self._bend_axis = (c.tilt[0] / tilt, c.tilt[1] / tilt) if tilt > 0 else (0.0, 0.0)

        # protocol timing: approach from `clearance` above the pin to the taught point
        self._z_start, self._z_final = p.approach_heights(c.clearance, c.fixture_z)
        self._t_align = (self._z_start - self._z_final) / p.approach_speed + p.alignment_duration
        longest = p.longest_protocol(c.clearance, c.fixture_z)
        _check_protocol(c, self._z_start, self._z_final, longest)
        self._n_max = int(math.ceil(longest / p.period)) + 2

        self._dt = p.period
        # controller gains and state (x, y, z)
        g = c.gain
        self._k = (g * p.adm_stiffness_lateral,) * 2 + (g * p.adm_stiffness_axial,)
        self._b = (g * p.adm_damping_lateral,) * 2 + (g * p.adm_damping_axial,)
        self._xa = [0.0, 0.0, 0.0]
        self._va = [0.0, 0.0, 0.0]

        # sensor errors: one noise stream per episode, drawn up front
        rng = np.random.default_rng(c.seed)
        scale = c.noise_scale * np.array([p.noise_force] * 3 + [p.noise_moment] * 3)
        noise = rng.standard_normal((self._n_max, 6)) * scale
        # clipped within half a period (SimParams refuses a larger spread): the time stamps
        # keep their order whatever the draw; the first stays at 0, the recording's start
        half = 0.49 * p.period
        self._jitter = (
            np.clip(rng.normal(0.0, p.time_jitter, self._n_max), -half, half)
            if p.time_jitter > 0 else None
        )  # fmt: skip
        if self._jitter is not None:
            self._jitter[0] = 0.0
        times = np.arange(self._n_max)[:, None] * p.period
        self._error = noise + np.asarray(c.ft_bias) + np.asarray(c.ft_drift) * times

        # initial state: hovering over the pin with the approach offset
        d.qpos[:4] = (c.offset[0], c.offset[1], self._z_start, 0.0)
        d.ctrl[:] = d.qpos[:4]
        d.mocap_pos[self._flank] = (0.0, 0.0, self.thread.free_height(0.0))
        # the structure lies below the pin's thread, out of an unengaged collar's reach; its
        # surface is placed at engagement (see _thread_forces)
        d.mocap_pos[self._structure] = (0.0, 0.0, p.thread_start - 2.0 * p.pitch - _COLLAR_Z0)
        mujoco.mj_forward(m, d)
        # tared before the approach; Python float rows: the same sums as numpy's, cheaper
        self._error = (self._error - d.sensordata[:6]).tolist()

        # protocol state
        self._stage = _ALIGN
        self._theta_cmd = 0.0
        self._t_stage = 0.0  # start time of the current stage
        self._theta_stage = 0.0
        self._history: list[float] = []
        self._k_step = 0
        self._signals = np.zeros((self._n_max, len(CHANNELS)), dtype=np.float32)
        self._phases = np.zeros(self._n_max, dtype=np.int8)
        self.events: dict[str, float] = {}
        self._bound = False  # the bind above stuck_bind at the latest cycle
        self._bind_rise = math.nan  # the start of the bind's latest stretch above it
        self._crest_e = math.nan
        self._screw_end = math.inf
        self.done = False
        self._episode: Episode | None = None

    def _ids(self, m: mujoco.MjModel) -> None:
        name2id = mujoco.mj_name2id
        self._collar = name2id(m, mujoco.mjtObj.mjOBJ_BODY, "collar")
        self._site = name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ft_site")
        self._crest = name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "crest")
        self._structure_geom = name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "structure")
        self._wrist_act = name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "wrist")
        self._grip_dof = m.jnt_dofadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "grip")]
        self._grip_qpos = m.jnt_qposadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "grip")]
        self._flank = m.body_mocapid[name2id(m, mujoco.mjtObj.mjOBJ_BODY, "thread_flank")]
        self._structure = m.body_mocapid[name2id(m, mujoco.mjtObj.mjOBJ_BODY, "structure")]
        self._contact_geoms = [
            g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]
        ]

    def _bind_views(self) -> None:
        """Views of the MjData arrays each cycle reads or writes (each ``d.<array>`` builds one)."""
        d = self.data
        self._sensordata, self._qpos, self._qvel, self._ctrl = d.sensordata, d.qpos, d.qvel, d.ctrl
        self._site_xmat, self._crest_xpos = d.site_xmat[self._site], d.geom_xpos[self._crest]
        self._structure_pos = d.mocap_pos[self._structure]
        self._flank_pos = d.mocap_pos[self._flank]
        self._collar_xfrc = d.xfrc_applied[self._collar, 2:]

    def __setstate__(self, state: dict) -> None:
        # a deep copy or an unpickled episode gets its own MjData: views of the original's would
        # go on reading and writing that one
        self.__dict__.update(state)
        self._bind_views()

    # --- public state ------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Time of the next sample (s); the number of samples taken times the period."""
        return self._k_step * self._dt

    @property
    def phase(self) -> str:
        """The protocol phase of the next sample."""
        return PHASES[self._stage if self._stage <= _SCREW else _SCREW]

    @property
    def last_phase(self) -> str:
        """The protocol phase of the newest recorded sample (as the finished episode labels it)."""
        if self._k_step == 0:
            raise RuntimeError(f"episode {self.id} has no sample yet: call step() first")
        return PHASES[self._phases[self._k_step - 1]]

    @property
    def n_samples(self) -> int:
        return self._k_step

    @property
    def last_time(self) -> float:
        """The newest recorded sample's time stamp (s), as the finished episode's ``time``
        holds it: its time-jitter included."""
        if self._k_step == 0:
            raise RuntimeError(f"episode {self.id} has no sample yet: call step() first")
        k = self._k_step - 1
        return k * self._dt + (float(self._jitter[k]) if self._jitter is not None else 0.0)

    # --- one control cycle --------------------------------------------------------------
    def step(self) -> np.ndarray:
        """Record the current sample, run one 12 ms control cycle, return the sample (18,)."""
        if self.done:
            raise RuntimeError(f"episode {self.id} is over: call finish() for the episode")
        k = self._k_step
        t = k * self._dt
        s, e = self._sensordata.tolist(), self._error[k]
        f0, f1, f2 = s[0] + e[0], s[1] + e[1], s[2] + e[2]
        x, y, z, theta, slip = self._qpos.tolist()
        vx, vy, vz, omega, _ = self._qvel.tolist()
        ox, oy, oz = self.params.work_origin
        self._signals[k] = (
            ox + 1000.0 * x, oy + 1000.0 * y, oz + 1000.0 * (z + _COLLAR_Z0),
            0.0, 0.0, math.degrees(theta),
            f0, f1, f2, s[3] + e[3], s[4] + e[4], s[5] + e[5],
            1000.0 * vx, 1000.0 * vy, 1000.0 * vz,
            0.0, 0.0, math.degrees(omega),
        )  # fmt: skip
        self._phases[k] = self._stage
        if "first_contact" not in self.events and self.data.ncon > 0:
            self.events["first_contact"] = t

        self._protocol(t, f2)
        self._admittance(f0, f1, f2)
        self._thread_forces(t, theta + slip)
        mujoco.mj_step(self.model, self.data, self.params.substeps)
        self._k_step = k + 1
        if t >= self._screw_end + self.params.settle - 1e-9 or self._k_step >= self._n_max:
            self._close()
        return self._signals[k].copy()

    def _protocol(self, t: float, axial: float) -> None:
        """Phase transitions and the wrist command."""
        p = self.params
        if self._stage == _ALIGN:
            if t >= self._t_align:
                self._stage, self._t_stage = _BACKSPIN, t
        elif self._stage == _BACKSPIN:
            if math.isinf(self._screw_end) and not self._paused():
                turned = p.backspin_speed * (t - self._t_stage)
                self._theta_cmd = -math.radians(turned)
                found = self._detect(t, axial)
                if found or turned >= p.backspin_max_angle:
                    self.events["backspin_end"] = t
                    self.events["thread_start_detected"] = float(found)
                    self._pause_end = t + p.pause
            elif t >= self._pause_end:
                self._stage, self._t_stage = _SCREW, t
                self._theta_stage = self._theta_cmd
                self._screw_end = t + p.screw_angle / p.screw_speed
                self.events["screwing_start"] = t
                self.events["screwing_end"] = self._screw_end
        else:
            turned = min(p.screw_angle, p.screw_speed * (t - self._t_stage))
            self._theta_cmd = self._theta_stage + math.radians(turned)
        self._ctrl[3] = self._theta_cmd

    def _paused(self) -> bool:
        return hasattr(self, "_pause_end")

    def _detect(self, t: float, axial: float) -> bool:
        """Thread-start detection: the axial load dips below its recent level (the click)."""
        p, hist = self.params, self._history
        hist.append(axial)
        n = int(round(p.backspin_window / p.period))
        if t - self._t_stage < 0.3 or len(hist) < n + 3:
            return False
        recent = (hist[-1] + hist[-2] + hist[-3]) / 3.0
        level = sum(hist[-n - 3 : -3]) / n
        return recent < level - p.backspin_drop

    def _admittance(self, f0: float, f1: float, f2: float) -> None:
        """M a + B v + K x = F_env on the measured force, semi-implicit Euler at 12 ms."""
        p = self.params
        r = self._site_xmat.tolist()
        # the sensor reads the flange's push on the tool: the environment's force is opposite
        env = (
            -(r[0] * f0 + r[1] * f1 + r[2] * f2),
            -(r[3] * f0 + r[4] * f1 + r[5] * f2),
            -(r[6] * f0 + r[7] * f1 + r[8] * f2),
        )
        dt, mass = self._dt, p.adm_mass
        k, b, xa, va = self._k, self._b, self._xa, self._va
        for i in (0, 1, 2):
            a = (env[i] - b[i] * va[i] - k[i] * xa[i]) / mass
            va[i] += a * dt
            xa[i] += va[i] * dt
        offset = self.conditions.offset
        z_ref = max(self._z_final, self._z_start - p.approach_speed * self._k_step * dt)
        ctrl = self._ctrl
        ctrl[0] = offset[0] + xa[0]
        ctrl[1] = offset[1] + xa[1]
        ctrl[2] = z_ref + xa[2]

    def _thread_forces(self, t: float, theta: float) -> None:
        """Thread state and torques from the collar's rotation ``theta`` (wrist + grip slip)."""
        th = self.thread
        cx, cy, cz = self._crest_xpos.tolist()
        gap = cz - CREST_RADIUS - th.height
        was_engaged = th.engaged
        if th.engaged and not th.seated and self._touches_structure(cz):
            th.seat(theta)
            self.events["seated"] = t
        out = th.update(theta, math.hypot(cx, cy), gap)
        if th.engaged and not was_engaged:
            self.events["thread_engagement"] = t
            self._crest_e = cz
            # the structure's surface: seat_angle of thread below the face at engagement
            # (the pin's protrusion through the stack, counted in degrees of thread)
            face = cz - _CREST_Z
            seat = self.conditions.seat_angle / 360.0 * self.params.pitch * th.advance
            self._structure_pos[2] = face - seat
        if th.engaged:
            bound = th.binding(theta - th.theta_e) > self.params.stuck_bind * self.capacity
            if bound and not self._bound:
                self._bind_rise = t
                self.events.setdefault("jam_onset", t)  # the first rise (a non-jam's protocol)
            self._bound = bound
        self._flank_pos[2] = out.flank_height
        # about +z: against screwing (screwing turns about -z)
        xfrc, (bx, by) = self._collar_xfrc, self._bend_axis
        xfrc[0] = out.lift
        xfrc[1] = out.bend * bx
        xfrc[2] = out.bend * by
        xfrc[3] = out.torque

    def _touches_structure(self, crest_z: float) -> bool:
        """Whether a contact involves the structure (only the face can, within 1 mm of it)."""
        near = crest_z - _CREST_Z - self._structure_pos[2] < 1e-3
        # a list search: numpy's compare-and-any costs several times more on a few contacts
        return bool(near) and self._structure_geom in self.data.contact.geom.ravel().tolist()

    # --- the end ----------------------------------------------------------------------
    def outcome_rule(self) -> tuple[Outcome, dict[str, float]]:
        """Read the outcome off the current (final) state of the collar on the pin.

        * **jammed**: the collar is stuck on the pin short of its seat: the thread engaged,
          the face never reached the structure, the collar stopped (its rotation, wrist plus
          slip in the gripper, lags the command by more than ``stall_lag``) and the thread
          binds where it stopped (bind at least ``stuck_bind`` of the torque that reaches the
          collar): it can neither be screwed on nor backed off;
        * **mounted**: otherwise, if the thread engaged and the collar seated on the structure
          or advanced along the pin by at least ``min_advance`` since engagement (a seated
          collar may end with the drive stalled or slipping in the gripper: it is tight). The
          rule does not check ``thread.stripped``: a thread that strips after the collar
          advanced ``min_advance`` or seated is mounted (a known gap, kept: changing it
          changes the data);
        * **not mounted**: otherwise (never engaged, rode over the thread start, engaged too
          late to advance, stripped before it advanced or seated, slipped in the gripper on a
          stiff collar, or never centred on the pin).

        The bind is :meth:`Thread.binding` at the final rotation, which ignores a strip.
        """
        d, p, th = self.data, self.params, self.thread
        wrist = float(d.qpos[3])
        collar = wrist + float(d.qpos[self._grip_qpos])
        lag = math.degrees(self._theta_cmd - collar)
        crest_z = float(d.geom_xpos[self._crest][2])
        advance = self._crest_e - crest_z if th.engaged else 0.0
        bind = th.binding(collar - th.theta_e) if th.engaged else 0.0
        stuck = th.engaged and not th.seated and lag > p.stall_lag
        if stuck and bind >= p.stuck_bind * self.capacity:
            outcome = Outcome.JAMMED
        elif th.engaged and (th.seated or advance >= p.min_advance):
            outcome = Outcome.MOUNTED
        else:
            outcome = Outcome.NOT_MOUNTED
        return outcome, {
            "rotation_lag_deg": lag,
            "wrist_lag_deg": math.degrees(self._theta_cmd - wrist),
            "grip_slip_deg": math.degrees(-float(d.qpos[self._grip_qpos])),
            "advance_mm": 1000.0 * advance,
            "bind_nm": bind,
            "seated": float(th.seated),
        }

    def _close(self) -> None:
        self.done = True
        n, p = self._k_step, self.params
        outcome, final = self.outcome_rule()
        events = {
            k: float(v)
            for k, v in self.events.items()
            if k in ("first_contact", "thread_engagement")
        }
        protocol = {k: float(v) for k, v in self.events.items() if k not in events}
        if outcome is Outcome.JAMMED and "jam_onset" in self.events:
            # a jam starts where the bind it stuck in rose: an earlier stretch that released
            # (debris's first hump) was passed, as on the debris that a mount passes
            events["jam_onset"] = float(self._bind_rise)
            first = protocol.pop("jam_onset")
            if first != events["jam_onset"]:
                protocol["first_bind_rise"] = first
        time = np.arange(n) * p.period
        if self._jitter is not None:
            time = time + self._jitter[:n]
        meta = {
            "conditions": self.conditions.to_dict(),
            "final": final,
            "protocol": protocol,
            "cross_threaded": self.thread.crossed,
            "simulator_version": SIM_VERSION,
        }
        self._episode = Episode(
            id=self.id, outcome=outcome, signals=self._signals[:n].copy(), time=time,
            phases=self._phases[:n].copy(), events=events, source="sim", meta=meta,
        )  # fmt: skip

    def finish(self) -> Episode:
        """Simulate the rest of the protocol (as if nobody intervened) and return the episode."""
        while not self.done:
            self.step()
        assert self._episode is not None
        return self._episode

    def render(self, width: int = 480, height: int = 360, camera: str | int = -1) -> np.ndarray:
        """An RGB frame (height, width, 3) of the scene now; needs an OpenGL backend."""
        from collar_gym.simulation.render import render_frame

        return render_frame(self._base_model, self.data, width, height, camera)
