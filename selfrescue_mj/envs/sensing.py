"""The rover's onboard sensors (IMU and wheel encoders, models/rover.xml) with noise, bias, resolution and latency, and the estimate of the paper's (x, v) made from them.

What is read (MuJoCo sensors, once per decision, after its last physics substep: a sample of the
state one substep, dt / 8 = 4 ms at S = 4, before the decision ends):

| reading | sensor | unit | per-decision error (``SensorOptions``) |
|---|---|---|---|
| pitch, nose up | ``imu_orientation`` (framequat at site ``imu``), what an attitude filter reports | rad | Gaussian ``pitch_std``, constant ``pitch_bias`` |
| pitch rate, nose up | ``imu_gyro`` (body y axis, sign turned) | rad/s | ``gyro_std``, ``gyro_bias`` |
| specific force along the chassis | ``imu_accel`` (body x axis) | m/s^2 | ``accel_std``, ``accel_bias`` |
| axle angles, chassis frame | ``front_axle_encoder``, ``rear_axle_encoder`` (jointpos) | rad, in whole counts of ``counts_per_rev`` | quantisation only |

Every reading reaches the estimator ``latency`` decisions late. The rate is the env's decision
rate, 1 / dt (31.3 Hz at S = 4).

The estimate is a complementary filter (an alpha-beta filter with a motion model), not a Kalman
filter. Its two sources fail in ways a fixed pair of gains separates well:

* Wheel odometry is smooth over a decision but the tyres slip: on the steep walls under throttle
  the rover hops off the heightfield's edges (1 to 3 of its 4 contacts) and the ideal motor spins
  an unloaded axle up to several times the ground speed (measured: pushing right, the better axle
  is still 0.4 m/s off in the median and 6 m/s rms). So the speed comes from a motion model
  (throttle, known thrust, gravity along the measured pitch), corrected by the encoders by
  ``SPEED_GAIN`` when they are believable: the slower axle in the driven direction, rejected
  (``slipping``) when it runs ahead of the model in that direction by more than a gate.
* The pitch against the known profile is an absolute position fix (its median error 0.002 rad
  against the terrain's slope angle under the chassis), but ambiguous (each pitch occurs at two
  places in the pit), blind where the slope is extremal (45 degrees at x = 0: the pitch does not
  change with x there) and wrong while airborne. The fix is taken by Newton's step from the
  estimate (so the ambiguity never arises), only where the grade changes with x, not while the
  wheels slip, gated; it moves the position by ``POSITION_GAIN`` and the speed by
  ``VELOCITY_FIX_GAIN`` of its innovation.

A Kalman filter would linearise that fix with a Jacobian that vanishes at x = 0 and would need
covariances for slip and hops that are anything but Gaussian; the gains here are four numbers,
which also fit a C controller. The accelerometer is read but not used in the filter: sampled once
a decision it aliases the tyres' contact chatter (its along-track acceleration was twice as far
off the truth, in the median, as the motion model's). The gyro is read for the stuck detector.

* x: the distance the axles' centres have rolled along the terrain offset by one wheel radius
  (``Track``), integrated from the speed, with the end wall on the map (it stops the rover at
  x = -1.15), mapped back to the paper's x. The datum is the start: the rover is told where it
  starts (at rest).
* v: the track speed times the cosine of the terrain's slope there, times dt / S.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, fields
from typing import Any

import mujoco
import numpy as np

from selfrescue_mj.core import terrain
from selfrescue_mj.core.grid import PAPER_HIGH, PAPER_LOW
from selfrescue_mj.envs.actions import THROTTLE

IMU_ORIENTATION, IMU_GYRO, IMU_ACCEL = "imu_orientation", "imu_gyro", "imu_accel"
ENCODERS = ("front_axle_encoder", "rear_axle_encoder")
"""The onboard sensors' names in models/rover.xml."""
AXLES = ("front_axle", "rear_axle")
"""The axles' bodies, whose rolling inertia the motion model counts."""
SPEED_GAIN = 0.3
"""Share of the encoders' speed taken each decision over the motion model's prediction."""
SLIP_GATE = 0.5
"""m/s: an encoder speed this far ahead of the model's in the driven direction is wheel spin..."""
AXLES_AGREE = 0.2
"""m/s: ...unless the two axles agree within this; then only a speed SPIN_GATE ahead is spin
(both axles in the air)."""
SPIN_GATE = 2.0
SLIP_PATIENCE = 30
"""Decisions of spin in a row after which the encoders are believed again (the model has lost the rover)."""
POSITION_GAIN = 0.5
"""Share of the terrain fix's innovation added to the position each decision."""
VELOCITY_FIX_GAIN = 0.05
"""Share of the terrain fix's innovation (over a decision) added to the speed: the beta of an
alpha-beta filter, so that the fix also ends the speed's drift while the tyres slip."""
FIX_MIN_SENSITIVITY = 0.5
"""The terrain fix is used only where the grade changes by at least this much per paper unit of x
(|d grade / dx|: 3 at the bottom, 0 at the 45-degree point and on the plateau)."""
FIX_GATE = 0.15
"""Paper units: a fix further than this from the estimate is dropped (a bump, a hop)."""
TRACK_SPACING = 1e-3
"""Paper units between the samples of the offset terrain's arc length (4 mm at S = 4): 2,301
samples, which the C controller carries as tables; interpolation between them is off by under a
micrometre."""
NOISE_STREAM = 7
"""The second word of the sensor noise's seed after a seeded reset, [seed, NOISE_STREAM]: a stream
apart from the env's own generator, which the same seed starts."""
CELLS = tuple(float(w) for w in (PAPER_HIGH - PAPER_LOW) / 20)
"""One cell of the paper's 20 x 20 grid in (x, v): the unit the estimate's errors are reported in."""


@dataclass(frozen=True)
class SensorOptions:
    """How the onboard readings differ from the truth. The defaults are a hobby-grade MEMS IMU
    filtered at the decision rate and a 1024-count encoder, read without delay."""

    pitch_std: float = 0.01
    """rad (0.6 degrees): an attitude filter's pitch."""
    pitch_bias: float = 0.0
    """rad, constant: a mounting error."""
    gyro_std: float = 0.01
    """rad/s."""
    gyro_bias: float = 0.0
    """rad/s, constant."""
    accel_std: float = 0.05
    """m/s^2."""
    accel_bias: float = 0.0
    """m/s^2, constant."""
    counts_per_rev: int = 1024
    """Encoder counts per axle revolution; 0: exact angles."""
    latency: int = 0
    """Decisions between a reading and its use."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"sensor option {f.name} must be a finite number, got {value!r}")
            if f.name.endswith("_std") and value < 0:
                raise ValueError(f"sensor option {f.name} must be at least 0, got {value}")
        for name, high in (("counts_per_rev", 2**24), ("latency", 100)):
            value = getattr(self, name)
            if not isinstance(value, int) or not 0 <= value <= high:
                raise ValueError(f"sensor option {name} must be a whole number in [0, {high}], got {value!r}")

    @classmethod
    def parse(cls, text: str) -> SensorOptions:
        """``"name=value,..."`` (the CLI's form); ValueError naming what is wrong."""
        values: dict[str, Any] = {}
        known = {f.name: f.type for f in fields(cls)}
        for part in filter(None, (p.strip() for p in text.split(","))):
            name, _, value = part.partition("=")
            if name not in known or not value:
                raise ValueError(f"sensor options are name=value pairs of {', '.join(known)}; got {part!r}")
            try:
                values[name] = int(value) if name in ("counts_per_rev", "latency") else float(value)
            except ValueError:
                raise ValueError(f"sensor option {name} must be a number, got {value!r}") from None
        return cls(**values)


DEFAULT = SensorOptions()
"""The onboard sensors' defaults: what ``--sensing onboard`` means without options."""
EXACT = SensorOptions(pitch_std=0.0, gyro_std=0.0, accel_std=0.0, counts_per_rev=0)
"""Readings without error: what the estimator's model alone costs."""


@dataclass(frozen=True)
class Reading:
    """One decision's onboard readings, in the units of the module's table."""

    pitch: float
    pitch_rate: float
    accel: float
    axle_angles: tuple[float, ...]
    """Each axle's encoder angle (front, rear), rad."""


class Sensors:
    """Reads the onboard sensors of a PitEscape env's MuJoCo data and spoils them as ``options`` say,
    from the generator ``rng``."""

    def __init__(self, options: SensorOptions, rng: np.random.Generator):
        self.options, self.rng = options, rng
        self._queue: deque[Reading] = deque()

    def attach(self, model: mujoco.MjModel) -> None:
        """Look the sensors up in ``model`` (again after a reset that built a new one); forget queued readings."""
        def span(name: str) -> slice:
            s = model.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0]) + int(s.dim[0]))

        self._quat, self._gyro, self._accel = span(IMU_ORIENTATION), span(IMU_GYRO), span(IMU_ACCEL)
        self._encoders = [span(name) for name in ENCODERS]
        self._queue.clear()

    def true_reading(self, data: mujoco.MjData) -> Reading:
        """The sensors' values without error."""
        d = data.sensordata
        w, qx, qy, qz = d[self._quat].tolist()
        pitch = math.atan2(2.0 * (qx * qz - w * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return Reading(pitch, -float(d[self._gyro][1]), float(d[self._accel][0]), tuple(float(d[e][0]) for e in self._encoders))

    def read(self, data: mujoco.MjData) -> Reading:
        """This decision's reading as the estimator gets it: spoilt, and ``latency`` decisions old
        (until that many have been read, the first one again)."""
        o = self.options
        true = self.true_reading(data)
        noise = self.rng.standard_normal(3).tolist()
        angles = true.axle_angles
        if o.counts_per_rev:
            count = 2.0 * math.pi / o.counts_per_rev
            angles = tuple(math.floor(angle / count) * count for angle in angles)
        reading = Reading(true.pitch + o.pitch_bias + o.pitch_std * noise[0], true.pitch_rate + o.gyro_bias + o.gyro_std * noise[1],
                          true.accel + o.accel_bias + o.accel_std * noise[2], angles)
        if not self._queue:
            self._queue.extend([reading] * o.latency)
        self._queue.append(reading)
        return self._queue.popleft()


class Track:
    """The terrain as the wheels' centres see it: the pit's profile (times ``depth_scale``, S metres
    a paper unit) offset along its normal by the wheel radius, sampled every TRACK_SPACING.

    ``arc(xc)`` is the distance rolled along that offset curve from the heightfield's start to
    above the contact point at paper x ``xc``; ``contact(arc)`` inverts it; ``chassis_x(xc)`` is
    the paper x of the axle centre above ``xc`` (behind the contact point on an up-slope by
    r sin(theta))."""

    def __init__(self, scale: float, depth_scale: float, wheel_radius: float):
        self.scale, self.depth, self.radius = scale, depth_scale, wheel_radius
        xc = np.arange(terrain.TERRAIN_X_MIN, terrain.TERRAIN_X_MAX + TRACK_SPACING, TRACK_SPACING)
        grade = depth_scale * terrain.along(terrain.pit_slope, xc)
        norm = np.sqrt(1.0 + grade * grade)
        centre_x = scale * xc - wheel_radius * grade / norm
        centre_z = scale * depth_scale * terrain.along(terrain.pit_height, xc) + wheel_radius / norm
        step = np.hypot(np.diff(centre_x), np.diff(centre_z))
        self._xc, self._arc = xc, np.concatenate([[0.0], np.cumsum(step)])
        self._chassis_x = centre_x / scale

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The samples: contact x, arc length (m) and chassis x, for the C controller."""
        return self._xc.copy(), self._arc.copy(), self._chassis_x.copy()

    def grade(self, xc: float) -> float:
        return self.depth * terrain.pit_slope(xc)

    def grade_change(self, xc: float) -> float:
        """d grade / dx at ``xc``, per paper unit."""
        return self.depth * terrain.pit_curvature(xc)

    def arc(self, xc: float) -> float:
        return float(np.interp(xc, self._xc, self._arc))

    def contact(self, arc: float) -> float:
        return float(np.interp(arc, self._arc, self._xc))

    def chassis_x(self, xc: float) -> float:
        return float(np.interp(xc, self._xc, self._chassis_x))

    def contact_of_chassis(self, x: float) -> float:
        return float(np.interp(x, self._chassis_x, self._xc))


@dataclass(frozen=True)
class Drive:
    """What the estimator's motion model knows of the rover: its motor and its inertia."""

    thrust: float
    """m/s^2 along the track at full throttle: gear / r over the mass with the wheels' rolling inertia."""
    gravity: float
    """m/s^2 along the track per unit of sin(slope): g times the mass over that effective mass."""
    wall_stop: float
    """Paper x of the chassis when its bumper meets the end wall (about -1.15)."""

    @classmethod
    def of(cls, model: mujoco.MjModel, scale: float, depth_scale: float) -> Drive:
        radius = float(model.geom("front_left_wheel").size[0])
        mass = float(model.body_subtreemass[model.body("chassis").id])
        rolling = sum(float(model.body_inertia[model.body(name).id][1]) for name in AXLES) / radius**2
        g = -float(model.opt.gravity[2])
        # The wall's face is square to the track at X_MIN: the bumper's centre stops its radius away along the track.
        angle = math.atan(depth_scale * terrain.pit_slope(terrain.X_MIN))
        stop = terrain.X_MIN + float(model.geom("bumper").size[0]) * math.cos(angle) / scale
        return cls(thrust=float(model.actuator_gear[0, 0]) / radius / (mass + rolling), gravity=g * mass / (mass + rolling), wall_stop=stop)


class Estimator:
    """The complementary filter of the module's docstring: (x, v) in paper units from Readings."""

    def __init__(self, track: Track, drive: Drive, dt: float, position_gain: float = POSITION_GAIN, speed_gain: float = SPEED_GAIN,
                 fix_gate: float = FIX_GATE, slip_gate: float = SLIP_GATE):
        self.track, self.drive, self.dt = track, drive, dt
        self.position_gain, self.speed_gain, self.fix_gate, self.slip_gate = position_gain, speed_gain, fix_gate, slip_gate

    def reset(self, x0: float, v0: float, reading: Reading) -> None:
        """Start from the known paper state (x0, v0) with the first reading as the odometry's datum."""
        t = self.track
        self._contact = t.contact_of_chassis(x0)
        self._arc = t.arc(self._contact)
        self._speed = v0 * t.scale / self.dt * math.sqrt(1.0 + t.grade(self._contact) ** 2)
        self._last = reading
        self._wall_arc = t.arc(t.contact_of_chassis(self.drive.wall_stop))
        self.slipping = self.fix_used = False
        self._slipped = 0

    def update(self, r: Reading, u: float) -> None:
        """One decision's reading, ``r``, after a decision of throttle ``u``."""
        t, dt, last = self.track, self.dt, self._last
        pitch = (r.pitch + last.pitch) / 2.0
        along = u * self.drive.thrust - self.drive.gravity * math.sin(pitch)  # the motion model's acceleration
        predicted = self._speed + along * dt
        # Each axle's roll over the decision (the encoders turn with the chassis), as an end speed.
        turned = r.pitch - last.pitch
        ends = [t.radius * ((a - b) - turned) / dt + along * dt / 2.0 for a, b in zip(r.axle_angles, last.axle_angles, strict=True)]
        # Driven tyres slip forward of the ground (and an axle lifted off a heightfield edge spins up
        # under the ideal motor): pushing right the slower axle reads nearer the truth, pushing
        # left the faster; coasting, their mean. Spin only ever runs a wheel ahead of the ground in
        # the driven direction: wheels behind the model (at the end wall, or losses the model lacks)
        # are believed, and so are coasting ones. Axles that agree take the wider gate (both
        # spinning takes a far larger jump off the model).
        measured = min(ends) if u > 0 else max(ends) if u < 0 else sum(ends) / len(ends)
        agree = max(ends) - min(ends) <= AXLES_AGREE
        ahead = (measured - predicted) * (1.0 if u > 0 else -1.0 if u < 0 else 0.0)
        self.slipping = ahead > (SPIN_GATE if agree else self.slip_gate)
        self._slipped = self._slipped + 1 if self.slipping else 0
        if self._slipped > SLIP_PATIENCE:  # not slip for so long: the model has lost the rover
            self.slipping, self._slipped, predicted = False, 0, measured
        speed = predicted if self.slipping else predicted + self.speed_gain * (measured - predicted)
        self._arc += (self._speed + speed) / 2.0 * dt
        self._speed, self._last = speed, r
        if self._arc <= self._wall_arc:  # the end wall is on the map: it stops the rover dead
            self._arc, self._speed = self._wall_arc, max(self._speed, 0.0)
        contact = t.contact(self._arc)
        sensitivity = t.grade_change(contact)
        self.fix_used = False
        # Not while the wheels spin: airborne off the crest the nose rises and the pitch is no fix.
        if abs(sensitivity) >= FIX_MIN_SENSITIVITY and not self.slipping:
            innovation = (math.tan(r.pitch) - t.grade(contact)) / sensitivity  # paper units of x
            if abs(innovation) <= self.fix_gate:
                self.fix_used = True
                innovation *= t.scale * math.sqrt(1.0 + t.grade(contact) ** 2)  # metres of arc, about
                self._arc += self.position_gain * innovation
                self._speed += VELOCITY_FIX_GAIN * innovation / dt  # an alpha-beta filter's beta: the fix corrects speed too
                contact = t.contact(self._arc)
        self._contact = contact

    @property
    def state(self) -> tuple[float, float]:
        """The estimated paper (x, v)."""
        t = self.track
        cos = 1.0 / math.sqrt(1.0 + t.grade(self._contact) ** 2)
        return t.chassis_x(self._contact), self._speed * cos * self.dt / t.scale


class Onboard:
    """A PitEscape env as its rover senses it: ``sensed_state()`` is the onboard estimate, so the
    training loop, evaluation and the rocking policy (all of which read ``env.unwrapped.sensed_state``)
    act on it; rewards and the episode's end stay the env's own, on the true state.

    Stands in for the unwrapped env (``unwrapped`` is itself; anything else is the env's), so pass
    it where an env goes: ``run_episode(Onboard(env, options, rng), grid, policy, ...)``.
    """

    def __init__(self, env, options: SensorOptions = DEFAULT, rng: np.random.Generator | None = None):
        base = env.unwrapped
        if not hasattr(base, "model") or not hasattr(base, "physics"):
            raise ValueError(f"onboard sensing needs the MuJoCo rover (PitEscape); {type(base).__name__} has no sensors")
        self.env, self.base = env, base
        self.sensors = Sensors(options, rng if rng is not None else np.random.default_rng(0))
        self.estimator: Estimator | None = None
        self._model = None
        self.last_reading: Reading | None = None

    @property
    def unwrapped(self) -> Onboard:
        return self

    def __getattr__(self, name: str):
        return getattr(self.base, name)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        out = self.base.reset(seed=seed, options=options)
        if seed is not None:  # a seeded reset seeds the noise too: a trial's readings follow from its seed (resume gives the same run)
            self.sensors.rng = np.random.default_rng([seed, NOISE_STREAM])
        base = self.base
        if base.model is not self._model:  # a randomised reset may have built a new model
            self._model = base.model
            radius = float(base.model.geom("front_left_wheel").size[0])
            self.estimator = Estimator(Track(base.scale, base.physics.depth_scale, radius), Drive.of(base.model, base.scale, base.physics.depth_scale), base.dt)
        self.sensors.attach(base.model)  # and a new start forgets the readings still queued
        self.last_reading = self.sensors.read(base.data)  # reset ends with mj_forward: the sensors see the start
        self.estimator.reset(*base.paper_state(), self.last_reading)
        return out

    def advance(self, action):
        result = self.base.advance(action)
        self.last_reading = self.sensors.read(self.base.data)
        self.estimator.update(self.last_reading, THROTTLE[action])
        return result

    def step(self, action):
        reward, terminated, info = self.advance(action)
        return self.base._get_obs(), reward, terminated, False, info

    def sensed_state(self) -> tuple[float, float]:
        return self.estimator.state

    def close(self) -> None:
        self.env.close()


def onboard_env(env, options: SensorOptions | str | None = None, seed: int = 0) -> Onboard:
    """``Onboard(env, options, default_rng(seed))``, ``options`` as SensorOptions or their text
    (``"pitch_std=0.02,latency=1"``); for ``evaluate --sensing onboard`` and ``train --sensing onboard``."""
    if isinstance(options, str):
        options = SensorOptions.parse(options)
    return Onboard(env, options or DEFAULT, np.random.default_rng(seed))


def estimate_errors(env, options: SensorOptions, policy: str, seed: int, decisions: int, start: tuple[float, float] | None = None,
                    restart_every: int = 1000) -> dict[str, Any]:
    """The estimate against the true state over ``decisions`` of ``policy``: ``"random"`` (uniform
    throttle) or ``"rocking"`` (u = sign of the true v), from ``start`` (default the bottom at rest),
    starting again after a rescue, a failure or ``restart_every`` decisions. Errors in cells of the
    20 x 20 grid: RMSE and worst |error| of x and of v."""
    rng = np.random.default_rng(seed)
    onboard = Onboard(env, options, np.random.default_rng([seed, 1]))
    x0, v0 = start if start is not None else (terrain.X_BOTTOM, 0.0)
    errors: list[tuple[float, float]] = []
    done_here = restart_every
    for _ in range(decisions):
        if done_here >= restart_every:
            onboard.reset(options={"x": x0, "v": v0})
            done_here = 0
        if policy == "random":
            action = int(rng.integers(3))
        elif policy == "rocking":
            action = 2 if onboard.paper_state()[1] >= 0.0 else 0
        else:
            raise ValueError(f"unknown soak policy {policy!r}; choose random or rocking")
        _, terminated, _ = onboard.advance(action)
        done_here = restart_every if terminated else done_here + 1
        (x, v), (xe, ve) = onboard.paper_state(), onboard.sensed_state()
        errors.append(((xe - x) / CELLS[0], (ve - v) / CELLS[1]))
    e = np.array(errors)
    return {"policy": policy, "seed": seed, "decisions": decisions, "options": asdict(options),
            "rmse_cells": np.sqrt(np.mean(e**2, axis=0)).tolist(), "worst_cells": np.abs(e).max(axis=0).tolist()}
