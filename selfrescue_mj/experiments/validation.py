"""An independent model of the rover (a rigid vehicle rolling without slip on the profile) against MuJoCo.

The independent model reads only the rover's masses, inertias and geometry from the compiled
MuJoCo model; its dynamics are written from the equations of motion, not from MuJoCo:

* Assumptions: planar (x, z) motion; the chassis is rigid; each axle's wheels roll without slip
  on y = h(x), the smooth profile ``S * depth * terrain.pit_height(X / S)`` (not the heightfield
  MuJoCo samples every PIT_COLUMN_SPACING); both axles always touch (so the rover has one degree
  of freedom); the tyres are rigid (no compliance, no sinkage); no air drag.
* Kinematics: a wheel of radius r rolling on the profile keeps its centre on the offset curve
  ``C(u) = (u, h(u)) + r n(u)`` (n the unit normal), and its absolute spin is the centre's speed
  along that curve over r. The generalised coordinate q is the rear wheel's contact X; the front
  contact u2(q) is where ``|C(u2) - C(q)|`` equals the wheelbase. The chassis' pitch phi (nose
  up) is the angle of the line through the two wheel centres.
* Lagrangian: ``T = 1/2 M(q) qdot^2`` with ``M = m_c |G'|^2 + I_c phi'^2 + sum_a (m_a + I_a / r^2) S_a'^2``
  (G the chassis' centre of mass, S_a the arc length of axle a's centre), ``V = g (m_c G_z + sum_a m_a C_a,z)``;
  so ``M qddot + 1/2 M' qdot^2 + V' = Q``.
* The motor: a torque tau between chassis and axles does work tau dpsi, psi the mean axle angle
  *relative to the chassis*, which is the wheels' absolute spin plus the nose-up pitch: the
  generalised force is ``Q = tau (S_1' + S_2') / (2 r) + tau phi'``. ``motor="dc"`` makes
  ``tau = tau_stall (u - psidot / omega_free)``.
* Contact forces (for the flip condition and for rolling resistance): each wheel's spin equation
  gives its friction ``F_a = (tau_a - I_a omegadot_a) / r``; the whole rover's linear and angular
  momentum balance then gives the two normal forces N_a (least squares of three equations in two
  unknowns, exact since the motion satisfies the third). A pair of wheels lifts where its N_a
  would turn negative: the model's assumption of both axles in contact fails there.
* Rolling resistance ``C_rr``: a torque ``C_rr r N_a`` at each axle against its spin, N_a from the
  motion without it (a first-order correction: the error is of order C_rr^2).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from selfrescue_mj.core import terrain
from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.envs import assets
from selfrescue_mj.envs.pit_escape import N_SUBSTEPS, V2_CANDIDATE, PitEscapeEnv

GRID_STEP = 0.001
"""Metres between the independent model's tabulated values of q (the rear contact's X)."""
NEWTON_ITERATIONS = 30
"""Newton steps placing the front contact on the wheelbase circle: converged to 1e-12 m in under 10."""
RTOL, ATOL = 1e-9, 1e-11
"""solve_ivp's tolerances: far below every difference the comparison reads."""
COAST_RELEASES = (-0.45, -0.2, 0.0)
"""Paper x of the coasting releases, at rest: a small swing about the floor, a middle one, one
from the steepest point (45 degrees)."""
COAST_SECONDS = 8.0
"""Seconds of coasting compared: four to six swings."""
STALL_SECONDS = 4.0
"""Seconds of full throttle from the bottom: past the first turning point."""
ESCAPE_SECONDS = 6.0
"""A straight-out run that has not reached the goal in this time never will (the first turning point comes first)."""
THRESHOLD_TOLERANCE = 0.0005
"""Bisection of the full-throttle escape threshold and of the flip point to this thrust-to-weight."""
FORCE_SAMPLES = 0.002
"""Seconds between the samples at which the independent model's normal forces are read."""
LIFT_TOLERANCE = 0.002
"""Bisection of the thrust at which the independent model first unloads a pair of wheels."""
FLIP_SCAN = tuple(round(0.80 + 0.01 * i, 2) for i in range(21))
"""Thrust-to-weight values at which MuJoCo's full-throttle run is checked for a flip."""
AGREEMENT = {
    "period": 0.02,
    "turning_point": 0.002,
    "stall": 0.01,
    "dc_stall": 0.04,
    "threshold": 0.01,
}
"""The agreement each quantity is held to (relative for the period, paper units of x or of
thrust-to-weight for the rest): the fidelity table states them and tests pin them."""
SET_WITH_THEIR_RESULTS = {"stall": "8113e42", "dc_stall": "e3cb54a"}
"""Tolerances fixed in the same commit as the result they are held to, so chosen after it was
seen: the page says so beside them (the agreement found, not a test passed)."""
DISSIPATION_SECONDS = {"coasting": 1.0, "full_throttle": 1.5, "rocking": 5.0}
"""How long each energy-accounting run lasts (coasting from x = 0, full throttle and rocking from
the bottom; rocking stops early at the goal)."""


# --- the rover's parameters, read from the compiled model ------------------------------------------
@dataclass(frozen=True)
class Rover:
    """The rigid rover's planar parameters (SI), as the compiled MuJoCo model has them."""

    chassis_mass: float
    chassis_pitch_inertia: float
    chassis_com: tuple[float, float]
    """The chassis' centre of mass in its frame (x forward, z up), metres."""
    axle_mass: float
    axle_spin_inertia: float
    rear_axle: tuple[float, float]
    front_axle: tuple[float, float]
    wheel_radius: float
    stall_torque: float
    """The total wheel torque at full throttle (the throttle's gear)."""
    gravity: float
    scale: float = terrain.DEFAULT_SCALE
    depth_scale: float = 1.0

    @classmethod
    def from_model(cls, m: mujoco.MjModel, scale: float = terrain.DEFAULT_SCALE, depth_scale: float = 1.0) -> Rover:
        chassis, front, rear = (m.body(name) for name in ("chassis", "front_axle", "rear_axle"))
        # Both axles the same: the model lumps them into one mass and one spin inertia.
        assert front.mass[0] == rear.mass[0] and front.inertia[1] == rear.inertia[1]
        return cls(
            chassis_mass=float(chassis.mass[0]), chassis_pitch_inertia=float(chassis.inertia[1]),
            chassis_com=(float(chassis.ipos[0]), float(chassis.ipos[2])),
            axle_mass=float(front.mass[0]), axle_spin_inertia=float(front.inertia[1]),
            rear_axle=(float(rear.pos[0]), float(rear.pos[2])), front_axle=(float(front.pos[0]), float(front.pos[2])),
            wheel_radius=float(m.geom("front_left_wheel").size[0]), stall_torque=float(m.actuator_gear[0, 0]),
            gravity=float(-m.opt.gravity[2]), scale=scale, depth_scale=depth_scale,
        )

    @property
    def mass(self) -> float:
        return self.chassis_mass + 2.0 * self.axle_mass

    @property
    def wheelbase(self) -> float:
        return math.dist(self.rear_axle, self.front_axle)

    def thrust_to_weight(self) -> float:
        """Full throttle's tractive force over the weight, stall torque / (r m g)."""
        return self.stall_torque / (self.wheel_radius * self.mass * self.gravity)

    def with_thrust(self, thrust_to_weight: float) -> Rover:
        return replace(self, stall_torque=thrust_to_weight * self.wheel_radius * self.mass * self.gravity)


def nominal_rover(**physics) -> Rover:
    """The rover of PitEscape-v1 (with PitPhysics options ``physics``) read from its compiled model."""
    return Rover.from_model(assets.load_pit(**physics), depth_scale=physics.get("depth_scale", 1.0))


# --- the profile and the wheels' offset curve -------------------------------------------------------
def profile(rover: Rover, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h, h' and h'' of the smooth pit profile in metres at world X."""
    s, d = rover.scale, rover.depth_scale
    x = np.asarray(X) / s
    h = s * d * terrain.along(terrain.pit_height, x)
    h1 = d * terrain.along(terrain.pit_slope, x)
    h2 = d * terrain.along(terrain.pit_curvature, x) / s
    return h, h1, h2


def offset_curve(rover: Rover, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel centres over contacts at X = u, and their derivative d/du: both of shape (len(u), 2)."""
    h, h1, h2 = profile(rover, u)
    k = np.sqrt(1.0 + h1 * h1)
    r = rover.wheel_radius
    centre = np.stack([u - r * h1 / k, h + r / k], axis=1)
    stretch = 1.0 - r * h2 / k**3  # 1 - r * curvature: the centre moves less than the contact on a concave floor
    return centre, np.stack([stretch, h1 * stretch], axis=1)


@dataclass
class Tables:
    """The rover's kinematics and its Lagrangian's terms tabulated over q, with derivatives."""

    q: np.ndarray
    columns: dict[str, np.ndarray]

    def spline(self):
        from scipy.interpolate import CubicSpline

        names = list(self.columns)
        spline = CubicSpline(self.q, np.stack([self.columns[n] for n in names], axis=1), axis=0)
        return names, spline


def tabulate(rover: Rover, q_range: tuple[float, float]) -> Tables:
    """Every function of q the equations of motion need, on a GRID_STEP grid over ``q_range`` (metres)."""
    q = np.arange(q_range[0], q_range[1] + GRID_STEP / 2, GRID_STEP)
    base = rover.wheelbase
    c1, dc1 = offset_curve(rover, q)
    u2 = q + base
    for _ in range(NEWTON_ITERATIONS):
        c2, dc2 = offset_curve(rover, u2)
        chord = c2 - c1
        length = np.linalg.norm(chord, axis=1)
        u2 = u2 - (length - base) * length / np.einsum("ij,ij->i", chord, dc2)
    c2, dc2 = offset_curve(rover, u2)
    chord = c2 - c1
    assert np.max(np.abs(np.linalg.norm(chord, axis=1) - base)) < 1e-9
    du2 = np.einsum("ij,ij->i", chord, dc1) / np.einsum("ij,ij->i", chord, dc2)  # d u2 / d q, from |chord| = base
    dc2 = dc2 * du2[:, None]
    # The chord's own inclination in the chassis frame (zero when the axles sit at one height).
    tilt = math.atan2(rover.front_axle[1] - rover.rear_axle[1], rover.front_axle[0] - rover.rear_axle[0])
    phi = np.arctan2(chord[:, 1], chord[:, 0]) - tilt
    dphi = (chord[:, 0] * (dc2[:, 1] - dc1[:, 1]) - chord[:, 1] * (dc2[:, 0] - dc1[:, 0])) / base**2
    # The chassis frame: world = rear centre + R(phi) (p - rear_axle), p in the frame (x fore, z up).
    rotation = np.stack([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])  # (2, 2, n)
    arm_com = np.subtract(rover.chassis_com, rover.rear_axle)
    arm_origin = -np.asarray(rover.rear_axle)
    com = c1 + np.einsum("ijn,j->ni", rotation, arm_com)
    origin = c1 + np.einsum("ijn,j->ni", rotation, arm_origin)
    perpendicular = np.stack([[-np.sin(phi), -np.cos(phi)], [np.cos(phi), -np.sin(phi)]])  # dR/dphi
    dcom = dc1 + np.einsum("ijn,j->ni", perpendicular, arm_com) * dphi[:, None]
    s1, s2 = np.linalg.norm(dc1, axis=1), np.linalg.norm(dc2, axis=1)  # d(arc length)/dq of each wheel centre
    r, ma, ia = rover.wheel_radius, rover.axle_mass, rover.axle_spin_inertia
    inertia = rover.chassis_mass * np.einsum("ij,ij->i", dcom, dcom) + rover.chassis_pitch_inertia * dphi**2 \
        + (ma + ia / r**2) * (s1**2 + s2**2)
    dpotential = rover.gravity * (rover.chassis_mass * dcom[:, 1] + ma * (dc1[:, 1] + dc2[:, 1]))
    columns = {
        "M": inertia, "dV": dpotential, "transmission": (s1 + s2) / (2.0 * r) + dphi,
        "origin_x": origin[:, 0], "phi": phi, "dphi": dphi, "s1": s1, "s2": s2,
        "com_x": com[:, 0], "com_z": com[:, 1], "dcom_x": dcom[:, 0], "dcom_z": dcom[:, 1],
        "c1_x": c1[:, 0], "c1_z": c1[:, 1], "dc1_x": dc1[:, 0], "dc1_z": dc1[:, 1],
        "c2_x": c2[:, 0], "c2_z": c2[:, 1], "dc2_x": dc2[:, 0], "dc2_z": dc2[:, 1],
        "u2": u2,
    }
    for name in ("M", "dphi", "s1", "s2", "dcom_x", "dcom_z", "dc1_x", "dc1_z", "dc2_x", "dc2_z"):
        columns["d" + name] = np.gradient(columns[name], GRID_STEP)
    potential = rover.gravity * (rover.chassis_mass * com[:, 1] + ma * (c1[:, 1] + c2[:, 1]))
    columns["V"] = potential
    return Tables(q, columns)


# --- the independent model ---------------------------------------------------------------------------
MOTORS = ("ideal", "dc")


@dataclass(frozen=True)
class Drive:
    """What drives the rover: a constant throttle u in [-1, 1], the motor, the rolling resistance."""

    throttle: float = 0.0
    motor: str = "ideal"
    free_speed: float = math.inf
    """rad/s of relative wheel speed at which the dc motor's torque at full throttle falls to zero."""
    rolling_resistance: float = 0.0


class RollingModel:
    """The rover as a one-degree-of-freedom rigid vehicle rolling on the profile (module docstring)."""

    def __init__(self, rover: Rover, q_range: tuple[float, float] | None = None):
        self.rover = rover
        s = rover.scale
        if q_range is None:  # the rear contact from just inside the end wall to the plateau's end, less a wheelbase
            q_range = (s * terrain.X_MIN, s * terrain.TERRAIN_X_MAX - rover.wheelbase - 0.05)
        self.tables = tabulate(rover, q_range)
        self._names, self._spline = self.tables.spline()
        self._index = {n: i for i, n in enumerate(self._names)}
        t = self.tables.columns
        self._x_of_q = (t["origin_x"], self.tables.q)  # the chassis origin's X, increasing with q

    def with_thrust(self, thrust_to_weight: float) -> RollingModel:
        """The same rover and tables with another motor (the kinematics do not depend on it)."""
        other = copy.copy(self)
        other.rover = self.rover.with_thrust(thrust_to_weight)
        return other

    def at(self, q: float) -> dict[str, float]:
        values = self._spline(q)
        return {n: float(values[i]) for n, i in self._index.items()}

    def q_of_x(self, x: float) -> float:
        """q where the chassis origin is at paper x."""
        xs, qs = self._x_of_q
        return float(np.interp(x * self.rover.scale, xs, qs))

    def paper_x(self, q) -> np.ndarray:
        xs, qs = self._x_of_q
        return np.interp(q, qs, xs) / self.rover.scale

    def torque(self, k: dict[str, float], qdot: float, drive: Drive) -> float:
        """The motor's total wheel torque at this state."""
        tau = drive.throttle * self.rover.stall_torque
        if drive.motor == "dc":
            tau = self.rover.stall_torque * (drive.throttle - k["transmission"] * qdot / drive.free_speed)
        return tau

    def acceleration(self, k: dict[str, float], qdot: float, tau: float) -> float:
        return (tau * k["transmission"] - k["dV"] - 0.5 * k["dM"] * qdot * qdot) / k["M"]

    def normal_forces(self, k: dict[str, float], qdot: float, qddot: float, tau: float) -> tuple[float, float]:
        """The terrain's normal force on the rear and front axle's wheels (N) in this motion."""
        rv = self.rover
        r, ma, ia = rv.wheel_radius, rv.axle_mass, rv.axle_spin_inertia

        def accel(name):  # second time derivative of a tabulated position, from its q-derivatives
            return np.array([k["d" + name + "_x"] * qddot + k["dd" + name + "_x"] * qdot**2,
                             k["d" + name + "_z"] * qddot + k["dd" + name + "_z"] * qdot**2])

        points = {"com": (rv.chassis_mass, accel("com")), "c1": (ma, accel("c1")), "c2": (ma, accel("c2"))}
        position = {n: np.array([k[n + "_x"], k[n + "_z"]]) for n in points}
        velocity = {n: np.array([k["d" + n + "_x"], k["d" + n + "_z"]]) * qdot for n in points}
        phidd = k["dphi"] * qddot + k["ddphi"] * qdot**2
        # Each wheel: spin omega = arc speed / r; I omegadot = tau_a - r F (F along the tangent, forward).
        friction, normals, tangents, contacts = [], [], [], []
        for a, speed_name in (("c1", "s1"), ("c2", "s2")):
            tangent = velocity[a] / np.linalg.norm(velocity[a]) if abs(qdot) > 1e-12 else \
                np.array([k["d" + a + "_x"], k["d" + a + "_z"]]) / k[speed_name]
            if abs(qdot) > 1e-12 and qdot < 0:
                tangent = -tangent
            normal = np.array([-tangent[1], tangent[0]])
            omegadot = (k[speed_name] * qddot + k["d" + speed_name] * qdot**2) / r
            friction.append((tau / 2.0 - ia * omegadot) / r)
            normals.append(normal)
            tangents.append(tangent)
            contacts.append(position[a] - r * normal)
        g = np.array([0.0, -rv.gravity])
        # Linear momentum: sum m a = sum m g + sum (N n + F t).
        rhs_force = sum(m * (acc - g) for m, acc in points.values()) - sum(f * t for f, t in zip(friction, tangents, strict=True))
        # Angular momentum about the world origin (y component, x -> z positive, i.e. nose-up):
        def cross(a, b):
            return a[0] * b[1] - a[1] * b[0]

        spin = ia * sum((k[s] * qddot + k["d" + s] * qdot**2) / r for s in ("s1", "s2"))
        # Wheel spin forward is about +y, i.e. negative in the x -> z sense; the chassis pitches nose up.
        angular = sum(m * cross(position[n], acc - g) for n, (m, acc) in points.items()) \
            + rv.chassis_pitch_inertia * phidd - spin
        angular -= sum(f * cross(c, t) for f, c, t in zip(friction, contacts, tangents, strict=True))
        a_matrix = np.array([[normals[0][0], normals[1][0]], [normals[0][1], normals[1][1]],
                             [cross(contacts[0], normals[0]), cross(contacts[1], normals[1])]])
        solution, *_ = np.linalg.lstsq(a_matrix, np.array([*rhs_force, angular]), rcond=None)
        return float(solution[0]), float(solution[1])

    def rhs(self, drive: Drive):
        def f(_t, y):
            q, qdot = y
            k = self.at(q)
            tau = self.torque(k, qdot, drive)
            qddot = self.acceleration(k, qdot, tau)
            if drive.rolling_resistance and qdot != 0.0:
                n_rear, n_front = self.normal_forces(k, qdot, qddot, tau)
                resist = drive.rolling_resistance * self.rover.wheel_radius * (max(n_rear, 0.0) * k["s1"] + max(n_front, 0.0) * k["s2"])
                qddot -= math.copysign(resist / self.rover.wheel_radius, qdot) / k["M"]
            return [qdot, qddot]

        return f

    def simulate(self, x0: float, seconds: float, drive: Drive = Drive(), *, samples: float = 0.001,
                 v0: float = 0.0, events=None):
        """Integrate from paper (x0, at rest unless v0: paper velocity) for ``seconds``: the solve_ivp result."""
        from scipy.integrate import solve_ivp

        q0 = self.q_of_x(x0)
        qdot0 = 0.0
        if v0:  # dX/dt = v0 S / dt, and dX/dq from the chassis origin's table
            dxdq = float(self._spline(q0, 1)[self._index["origin_x"]])
            qdot0 = v0 * self.rover.scale / terrain.decision_period(self.rover.scale) / dxdq
        times = np.arange(0.0, seconds, samples)
        return solve_ivp(self.rhs(drive), (0.0, seconds), [q0, qdot0], t_eval=times, rtol=RTOL, atol=ATOL,
                         method="DOP853", events=events, max_step=0.01)

    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Mechanical energy (J) along a trajectory: 1/2 M qdot^2 + V."""
        values = self._spline(q)
        return 0.5 * values[:, self._index["M"]] * qdot**2 + values[:, self._index["V"]]

    def turning_point_after_loss(self, x0: float, lost: float) -> float:
        """Paper x across the floor where released at rest from x0 the rover stops, having lost
        ``lost`` J: where the potential is the release's less the loss."""
        t = self.tables
        q0, floor = self.q_of_x(x0), self.q_of_x(terrain.X_BOTTOM)
        side = (t.q < floor) if q0 > floor else (t.q > floor)
        target = float(self._spline(q0)[self._index["V"]]) - lost
        qs, potential = t.q[side], t.columns["V"][side]
        order = np.argsort(potential)
        return float(self.paper_x(np.interp(target, potential[order], qs[order])))

    def small_oscillation_period(self) -> float:
        """2 pi sqrt(M / V'') at the floor, seconds."""
        q0 = self.q_of_x(terrain.X_BOTTOM)
        stiffness = float(self._spline(q0, 1)[self._index["dV"]])
        return 2.0 * math.pi * math.sqrt(self.at(q0)["M"] / stiffness)


# --- reading trajectories (either model) -------------------------------------------------------------
def turning_points(t: np.ndarray, x: np.ndarray) -> list[tuple[float, float]]:
    """(time, x) at each reversal of x(t), refined by a parabola through the three samples about it."""
    dx = np.diff(x)
    points = []
    for i in np.nonzero(np.sign(dx[1:]) * np.sign(dx[:-1]) < 0)[0] + 1:
        a, b, c = x[i - 1], x[i], x[i + 1]
        curvature = a - 2 * b + c
        shift = 0.5 * (a - c) / curvature if curvature else 0.0
        h = t[i + 1] - t[i]
        points.append((float(t[i] + shift * h), float(b - 0.25 * (a - c) * shift)))
    return points


def crossing_period(t: np.ndarray, x: np.ndarray, centre: float) -> float:
    """Mean time between successive upward crossings of x = centre (linear interpolation)."""
    y = x - centre
    ups = [t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i]) for i in range(len(y) - 1) if y[i] < 0 <= y[i + 1]]
    return float(np.mean(np.diff(ups)))


# --- MuJoCo's side -----------------------------------------------------------------------------------
def mujoco_run(x0: float, seconds: float, throttle: float, v0: float = 0.0, **physics) -> dict[str, np.ndarray]:
    """PitEscape at paper (x0, v0) under a constant throttle, every substep: time, paper x, energy (J)."""
    env = PitEscapeEnv(**physics)
    env.reset(options={"x": x0, "v": v0})
    m, d = env.model, env.data
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY  # only computes data.energy: the dynamics are untouched
    env.set_throttle(throttle)
    n = round(seconds / m.opt.timestep)
    t, x, e, up = (np.empty(n) for _ in range(4))
    for i in range(n):
        mujoco.mj_step(m, d)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        t[i], x[i], e[i] = d.time, d.qpos[0] / env.scale, d.energy.sum()
        up[i] = env.chassis_up_cosine()
    mass = float(m.body_subtreemass[m.body("chassis").id])
    env.close()
    return {"t": t, "x": x, "energy": e, "up": up, "mass": mass}


def mujoco_drives_out(thrust: float, **physics) -> tuple[bool, str | None]:
    """Full throttle from rest at the bottom: (reached the goal, failure) before the first rollback."""
    env = PitEscapeEnv(thrust_to_weight=thrust, **physics)
    env.reset()
    highest = -math.inf
    for _ in range(round(ESCAPE_SECONDS / env.dt)):
        _, terminated, info = env.advance(2)
        x = info["paper_x"]
        if terminated:
            env.close()
            return info["rescued"], info["failure"]
        if x < highest - 1e-3:
            break
        highest = max(highest, x)
    env.close()
    return False, None


def bisect(drives_out, low: float, high: float, tolerance: float = THRESHOLD_TOLERANCE) -> float:
    """The least thrust in [low, high] for which ``drives_out`` holds (it must not at low, must at high)."""
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if drives_out(middle) else (middle, high)
    return 0.5 * (low + high)


# --- the comparisons -----------------------------------------------------------------------------------
def coasting(model: RollingModel, x0: float) -> dict:
    """Turning points and energy per swing of both models released at rest at x0."""
    sim = model.simulate(x0, COAST_SECONDS)
    x_ind = model.paper_x(sim.y[0])
    run = mujoco_run(x0, COAST_SECONDS, 0.0)
    mj_points = turning_points(run["t"], run["x"])
    ind_points = turning_points(sim.t, x_ind)
    # Energy at each MuJoCo turning point (at rest there: potential alone), per unit mass.
    # From the release (at rest: a turning point too) to each reversal.
    mj_energy = [float(run["energy"][0]) / model.rover.mass]
    mj_energy += [float(np.interp(tp, run["t"], run["energy"])) / model.rover.mass for tp, _ in mj_points]
    lost = [a - b for a, b in itertools.pairwise(mj_energy)]
    ind_energy = model.energy(sim.y[0], sim.y[1])
    return {
        "independent_given_loss": model.turning_point_after_loss(x0, (mj_energy[0] - mj_energy[1]) * model.rover.mass),
        "release": x0,
        "mujoco_turning_points": [p for _, p in mj_points],
        "independent_turning_points": [p for _, p in ind_points],
        "mujoco_turning_times": [t for t, _ in mj_points],
        "independent_turning_times": [t for t, _ in ind_points],
        "mujoco_energy_lost_per_swing": lost,
        "mujoco_energy_at_release": float(run["energy"][0]) / model.rover.mass,
        "independent_energy_drift": float(np.ptp(ind_energy)) / model.rover.mass,
    }


def period(model: RollingModel, x0: float = COAST_RELEASES[0]) -> dict:
    sim = model.simulate(x0, COAST_SECONDS)
    run = mujoco_run(x0, COAST_SECONDS, 0.0)
    dt = terrain.decision_period(model.rover.scale)
    return {
        "release": x0,
        "linear": model.small_oscillation_period() / dt,
        "independent": crossing_period(sim.t, model.paper_x(sim.y[0]), terrain.X_BOTTOM) / dt,
        "mujoco": crossing_period(run["t"], run["x"], terrain.X_BOTTOM) / dt,
        "equation_1": 2.0 * math.pi / math.sqrt(3.0 * terrain.GRAVITY),
    }


def stall(model: RollingModel, motor: str = "ideal") -> dict:
    """The first turning point of full throttle from rest at the bottom, in both models (and equation (1))."""
    free_speed = terrain.DC_FREE_SPEED if motor == "dc" else math.inf
    sim = model.simulate(terrain.X_BOTTOM, STALL_SECONDS, Drive(throttle=1.0, motor=motor, free_speed=free_speed))
    return {
        "independent": turning_points(sim.t, model.paper_x(sim.y[0]))[0][1],
        "mujoco": mujoco_stall(motor=motor),
        "equation_1": equation_1_stall(),
    }


def mujoco_stall(**physics) -> float:
    run = mujoco_run(terrain.X_BOTTOM, STALL_SECONDS, 1.0, **physics)
    return turning_points(run["t"], run["x"])[0][1]


def equation_1_stall() -> float:
    """The highest x equation (1) reaches under full throttle from rest at the bottom."""
    x, v, highest = terrain.X_BOTTOM, 0.0, terrain.X_BOTTOM
    for _ in range(1000):
        v = min(max(v + terrain.FORCE - terrain.GRAVITY * terrain.slope(x), -terrain.V_MAX), terrain.V_MAX)
        x += v
        if v < 0:
            return highest
        highest = max(highest, x)
    return highest


def independent_drives_out(model: RollingModel, thrust: float) -> bool:
    """Full throttle from rest at the bottom in the independent model: reaches the goal before rolling back."""
    strong = model.with_thrust(thrust)
    goal_q = strong.q_of_x(terrain.X_GOAL)

    def reached(_t, y):
        return y[0] - goal_q

    def rolled_back(t, y):
        return y[1] if t > 0.05 else 1.0

    reached.terminal = rolled_back.terminal = True
    sim = strong.simulate(terrain.X_BOTTOM, ESCAPE_SECONDS, Drive(throttle=1.0), events=[reached, rolled_back])
    return len(sim.t_events[0]) > 0


def threshold(model: RollingModel) -> dict:
    return {
        "work_energy": terrain.straight_out_thrust(model.rover.depth_scale),
        "independent": bisect(lambda f: independent_drives_out(model, f), 0.5, 0.65),
        "mujoco": bisect(lambda f: mujoco_drives_out(f)[0], 0.5, 0.65),
    }


def least_normal_force(model: RollingModel, thrust: float) -> dict:
    """Full throttle from rest at the bottom to the goal: the least normal force on the rear and the
    front pair of wheels over the weight, and the paper x where each is least."""
    strong = model.with_thrust(thrust)
    goal_q = strong.q_of_x(terrain.X_GOAL)

    def reached(_t, y):
        return y[0] - goal_q

    reached.terminal = True
    drive = Drive(throttle=1.0)
    sim = strong.simulate(terrain.X_BOTTOM, ESCAPE_SECONDS, drive, events=[reached], samples=FORCE_SAMPLES)
    weight = strong.rover.mass * strong.rover.gravity
    forces = np.array([strong.normal_forces(k, qdot, strong.acceleration(k, qdot, strong.torque(k, qdot, drive)),
                                            strong.torque(k, qdot, drive))
                       for k, qdot in ((strong.at(q), qdot) for q, qdot in sim.y.T)]) / weight
    where = strong.paper_x(sim.y[0, np.argmin(forces, axis=0)])
    return {"rear": float(forces[:, 0].min()), "front": float(forces[:, 1].min()),
            "rear_x": float(where[0]), "front_x": float(where[1]), "escaped": len(sim.t_events[0]) > 0}


def independent_lift_thrust(model: RollingModel) -> dict:
    """The least thrust-to-weight at which full throttle, driving out, unloads a pair of wheels (N = 0)."""
    def lifts(f):
        forces = least_normal_force(model, f)
        return min(forces["rear"], forces["front"]) <= 0.0

    thrust = bisect(lifts, terrain.straight_out_thrust(model.rover.depth_scale) + 0.01, 1.0, LIFT_TOLERANCE)
    return {"thrust": thrust, **least_normal_force(model, thrust + THRESHOLD_TOLERANCE)}


def mujoco_flip_scan() -> dict[str, str | None]:
    """MuJoCo's full-throttle run from the bottom at each FLIP_SCAN thrust: "rescued", "flipped", ..."""
    results = {}
    for thrust in FLIP_SCAN:
        rescued, failure = mujoco_drives_out(thrust)
        results[f"{thrust:.2f}"] = "rescued" if rescued else (failure or "stalled")
    return results


def rocking(x: float, v: float) -> float:
    """Push along the motion: the throttle of the rocking escape."""
    return 1.0 if v >= 0 else -1.0


COLUMN_REFINES = (1, 2, 4)
"""Heightfield refinements (column_refine) whose coasting loss validate() measures."""


def facet_losses(x0: float = COAST_RELEASES[-1]) -> dict[str, float]:
    """MuJoCo's energy lost (J/kg) over the first half swing from paper x0 at rest, by column_refine."""
    losses = {}
    for refine in COLUMN_REFINES:
        run = mujoco_run(x0, COAST_SECONDS / 2, 0.0, column_refine=refine)
        first = turning_points(run["t"], run["x"])[0][0]
        losses[str(refine)] = (run["energy"][0] - float(np.interp(first, run["t"], run["energy"]))) / run["mass"]
    return losses


def contact_dissipation(x0: float, seconds: float, throttle, **physics) -> dict[str, float]:
    """Where MuJoCo's rover loses energy (J/kg) from paper x0 at rest under ``throttle`` (a constant,
    or a function of the paper (x, v) read at each decision): the work of the tyres' contact forces
    split into the normal direction (the soft contacts' damping, at the heightfield's prism edges)
    and the tangential one (tyre slip), the rest of the contacts', the motor's work, and the change
    of mechanical energy; the run stops early at the goal."""
    env = PitEscapeEnv(**physics)
    env.reset(options={"x": x0})
    m, d = env.model, env.data
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    tyres = {m.geom(f"{axle}_{side}_wheel").id for axle in ("front", "rear") for side in ("left", "right")}
    force, jacobian = np.zeros(6), np.zeros((3, m.nv))
    normal = tangential = elsewhere = work = fastest = 0.0
    axles = [m.joint(name).dofadr[0] for name in assets.AXLES]
    two_contacts = 0
    steps = round(seconds / m.opt.timestep)
    energy0 = _mechanical_energy(m, d)
    policy = throttle if callable(throttle) else (lambda _x, _v: throttle)
    for step in range(steps):
        if step % N_SUBSTEPS == 0:
            x, v = env.paper_state()
            if x >= terrain.X_GOAL:
                break
            env.set_throttle(policy(x, v))
        angle = env._axle_angle()
        mujoco.mj_step(m, d)
        work += m.actuator_gear[0, 0] * float(d.actuator_force[0]) * (env._axle_angle() - angle)
        per_tyre: dict[int, int] = {}
        for i in range(d.ncon):
            contact = d.contact[i]
            rover = contact.geom2 if m.geom_bodyid[contact.geom2] else contact.geom1  # the world's geoms do not move
            mujoco.mj_contactForce(m, d, i, force)  # on geom2 from geom1, in the contact frame
            mujoco.mj_jac(m, d, jacobian, None, contact.pos, m.geom_bodyid[rover])
            velocity = contact.frame.reshape(3, 3) @ (jacobian @ d.qvel) * (1.0 if rover == contact.geom2 else -1.0)
            power = force[:3] * velocity * m.opt.timestep
            if rover not in tyres:  # the side walls, the end wall's bumper
                elsewhere += float(power.sum())
                continue
            per_tyre[rover] = per_tyre.get(rover, 0) + 1
            normal += float(power[0])
            tangential += float(power[1] + power[2])
        two_contacts += sum(1 for n in per_tyre.values() if n > 1)
        fastest = max(fastest, float(np.max(np.abs(d.qvel[axles]))))
    steps = step + 1
    mass = float(m.body_subtreemass[m.body("chassis").id])
    result = {"normal": normal / mass, "tangential": tangential / mass, "elsewhere": elsewhere / mass, "motor_work": work / mass,
              "energy_change": (_mechanical_energy(m, d) - energy0) / mass, "two_contact_share": two_contacts / (4 * steps),
              "fastest_axle": fastest}
    env.close()
    return result


def _mechanical_energy(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    mujoco.mj_energyPos(m, d)
    mujoco.mj_energyVel(m, d)
    return float(d.energy.sum())


def equivalent_rolling_resistance(model: RollingModel, x0: float, lost: float) -> float:
    """The C_rr that would lose ``lost`` J/kg over the first half swing from x0 at rest: the loss
    over the integral of the normal load along the wheels' path (the independent model's)."""
    sim = model.simulate(x0, COAST_SECONDS, samples=FORCE_SAMPLES)
    first = turning_points(sim.t, model.paper_x(sim.y[0]))[0][0]
    rolling = 0.0
    for q, qdot in sim.y[:, sim.t <= first].T:
        k = model.at(q)
        rear, front = model.normal_forces(k, qdot, model.acceleration(k, qdot, 0.0), 0.0)
        rolling += (rear * k["s1"] + front * k["s2"]) * abs(qdot) * FORCE_SAMPLES
    return lost * model.rover.mass / rolling


# --- a candidate v2 ----------------------------------------------------------------------------------
CANDIDATE_FLIP_SCAN = tuple(round(0.60 + 0.02 * i, 2) for i in range(21))
"""Thrust-to-weight values at which the nominal and the candidate rover are checked for a flip."""


def rocking_escape(**physics) -> int | None:
    """Decisions "push along the motion" takes to escape from the bottom at rest (None: failed or 1000 passed)."""
    env = PitEscapeEnv(**physics)
    env.reset()
    for decision in range(1, 1001):
        x, v = env.paper_state()
        _, terminated, info = env.advance(2 if rocking(x, v) > 0 else 0)
        if terminated:
            env.close()
            return decision if info["rescued"] else None
    env.close()
    return None


def rover_summary(**physics) -> dict:
    """The measures that tell one MuJoCo rover from another: rocking escape, stall, threshold, slip
    share of full throttle's work, the first half swing's loss from x = 0, the thrusts that flip it."""
    throttle = contact_dissipation(terrain.X_BOTTOM, 1.5, 1.0, **physics)
    coast = mujoco_run(COAST_RELEASES[-1], COAST_SECONDS / 2, 0.0, **physics)
    first = turning_points(coast["t"], coast["x"])[0][0]
    return {
        "physics": physics,
        "rocking_escape": rocking_escape(**physics),
        "stall": mujoco_stall(**physics),
        "dc_stall": mujoco_stall(motor="dc", **physics),
        "threshold": bisect(lambda f: mujoco_drives_out(f, **physics)[0], 0.5, 0.65),
        "slip_share": -throttle["tangential"] / throttle["motor_work"],
        "coasting_loss": (coast["energy"][0] - float(np.interp(first, coast["t"], coast["energy"]))) / coast["mass"],
        "flips": [f for f in CANDIDATE_FLIP_SCAN if mujoco_drives_out(f, **physics)[1] == "flipped"],
    }


# --- the fidelity table ---------------------------------------------------------------------------------
VALIDATION_JSON = Path("data") / "validation.json"
"""Where run_validation saves its numbers, under the docs folder."""
VALIDATION_MD = "VALIDATION.md"
"""The page render() writes from them, in the docs folder."""


def validate() -> dict:
    """Every comparison of the independent model with MuJoCo (about a minute and a half on 2 cores)."""
    model = RollingModel(nominal_rover())
    coasts = [coasting(model, x0) for x0 in COAST_RELEASES]
    for coast in coasts:
        coast["equivalent_rolling_resistance"] = equivalent_rolling_resistance(
            model, coast["release"], coast["mujoco_energy_lost_per_swing"][0])
    return {
        "mujoco": mujoco.__version__,
        "tyre_solref": [float(v) for v in assets.load_pit().geom("front_left_wheel").solref],
        "rover": asdict(model.rover),
        "agreement": AGREEMENT,
        "period": period(model),
        "coasting": coasts,
        "stall": stall(model),
        "dc_stall": stall(model, "dc"),
        "threshold": threshold(model),
        "lift": independent_lift_thrust(model),
        "flip_scan": mujoco_flip_scan(),
        "facet_losses": facet_losses(),
        "candidates": [rover_summary(), rover_summary(**V2_CANDIDATE)],
        "dissipation": {
            "coasting": contact_dissipation(0.0, DISSIPATION_SECONDS["coasting"], 0.0),
            "full_throttle": contact_dissipation(terrain.X_BOTTOM, DISSIPATION_SECONDS["full_throttle"], 1.0),
            "rocking": contact_dissipation(terrain.X_BOTTOM, DISSIPATION_SECONDS["rocking"], rocking),
        },
    }


def run_validation(docs: Path) -> Path:
    """Compute the comparisons, save them as docs/data/validation.json and write docs/VALIDATION.md
    from that file; the page's path."""
    data = validate()
    write_text_atomic(docs / VALIDATION_JSON, json.dumps(data, indent=1, default=float) + "\n")
    return page_from_data(docs)


def page_from_data(docs: Path) -> Path:
    """docs/VALIDATION.md written from docs/data/validation.json alone, without simulating."""
    source = docs / VALIDATION_JSON
    try:
        data = json.loads(source.read_text())
    except FileNotFoundError:
        raise ValueError(f"{source} does not exist: run selfrescue-mj validate without --from-data first") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{source} is not valid JSON ({err})") from None
    page = docs / VALIDATION_MD
    write_text_atomic(page, render(data))
    return page


def _f(value: float, digits: int = 3) -> str:
    return f"{value:.{digits}f}"


def _held(error: float, name: str, agree: dict, resolution: float = 0.0, digits: int = 4, percent: bool = False) -> tuple[bool, str]:
    """Whether ``error`` (plus the measurement's ``resolution``, a bisection's step) is within the
    tolerance ``agree[name]``, and the table's words for it (a tolerance set with its result says so)."""
    tolerance = agree[name]
    holds = error + resolution <= tolerance
    shown = f"{error:.2%}" if percent else f"{error:.{digits}f}" + (f" +- {resolution:g}" if resolution else "")
    words = (f"within {tolerance:.0%}" if percent else f"within {tolerance:g}") if holds else (
        f"**outside** {tolerance:.0%}" if percent else f"**outside** {tolerance:g}")
    post_hoc = f"; tolerance set with this result, {SET_WITH_THEIR_RESULTS[name]}" if name in SET_WITH_THEIR_RESULTS else ""
    return holds, f"{words} (is {shown}{post_hoc})"


def _residual(d: dict[str, float]) -> float:
    """The energy-accounting run's change of mechanical energy that its columns do not account for."""
    return d["energy_change"] - (d["motor_work"] + d["normal"] + d["tangential"] + d["elsewhere"])


def _bands(values: Sequence[float], scan: Sequence[float]) -> int:
    """How many runs of consecutive scanned values ``values`` make (1: one band)."""
    index = [int(np.argmin(np.abs(np.asarray(scan) - v))) for v in values]  # the nearest scanned value: data may outlive a rescan
    return sum(1 for i, j in itertools.pairwise([-2, *index]) if j != i + 1)


def _scan_flips(data: dict) -> list[float]:
    """The thrusts of v1's fine full-throttle scan (FLIP_SCAN) at which the rover turned over."""
    return [float(t) for t, outcome in data["flip_scan"].items() if outcome == "flipped"]


def _candidate_words(data: dict) -> str:
    """What the candidate v2 changes, each clause from the two rows."""
    v1, v2 = data["candidates"]
    st, scan = data["stall"]["independent"], CANDIDATE_FLIP_SCAN
    clauses = [f"slip {'less' if v2['slip_share'] < v1['slip_share'] else 'more'} ({v2['slip_share']:.0%} of full throttle's work"
               f" against {v1['slip_share']:.0%})",
               f"stall {'nearer' if abs(v2['stall'] - st) < abs(v1['stall'] - st) else 'no nearer'} the rigid rover"]
    if v1["flips"] and v2["flips"]:
        bands = (_bands(v1["flips"], scan), _bands(v2["flips"], scan))
        # The finer scan of v1 below has values this one steps over, so its first flip can come earlier.
        fine = _scan_flips(data)
        finer = (f"; the finer scan below first flips it at {min(fine):.2f}" if fine and min(fine) < min(v1["flips"]) else "")
        clauses.append(f"flip from {min(v2['flips']):.2f} (v1 from {min(v1['flips']):.2f} on this scan{finer}) in {bands[1]} band(s) "
                       f"of the scan, v1 in {bands[0]}")
    return ", ".join(clauses)


def _stall_threshold_words(stall_ok: bool, threshold_ok: bool, agree: dict) -> str:
    checks = (("the stall point", stall_ok), ("the escape threshold", threshold_ok))
    held, missed = [name for name, ok in checks if ok], [name for name, ok in checks if not ok]
    words = (" and ".join(held) + (" agree within their tolerances" if len(held) > 1 else " agrees within its tolerance") if held else "")
    if missed:
        words += ("; " if words else "") + " and ".join(missed) + (" fall outside theirs" if len(missed) > 1 else " falls outside its")
    post_hoc = "; the stall's was set with its result" if "stall" in SET_WITH_THEIR_RESULTS else ""
    return words[0].upper() + words[1:] + f" ({agree['stall']:g} and {agree['threshold']:g}{post_hoc})."


def render(data: dict) -> str:
    """docs/VALIDATION.md from validation.json's ``data``: every number on the page is one of its."""
    p, st, th, lift, agree = data["period"], data["stall"], data["threshold"], data["lift"], data["agreement"]
    dc = data["dc_stall"]
    coasts = data["coasting"]
    flips = _scan_flips(data)
    kept = [float(t) for t, outcome in data["flip_scan"].items() if outcome == "rescued" and flips and float(t) > min(flips)]
    first_turn = next(c for c in coasts if c["release"] == 0.0)["mujoco_turning_times"][0]
    period_error = abs(p["mujoco"] - p["independent"]) / p["independent"]
    period_ok, period_words = _held(period_error, "period", agree, percent=True)
    turns = [_held(abs(c["mujoco_turning_points"][0] - c["independent_turning_points"][0]), "turning_point", agree) for c in coasts]
    stall_ok, stall_words = _held(abs(st["mujoco"] - st["independent"]), "stall", agree)
    _, dc_words = _held(abs(dc["mujoco"] - dc["independent"]), "dc_stall", agree)
    threshold_ok, threshold_words = _held(abs(th["mujoco"] - th["independent"]), "threshold", agree, THRESHOLD_TOLERANCE)
    coast_rr = [c["equivalent_rolling_resistance"] for c in coasts]
    rr_grows = all(a < b for a, b in itertools.pairwise(coast_rr))
    rows = [
        ("small-oscillation period from x = {:.2f}, decisions".format(p["release"]), f"{_f(p['equation_1'], 2)} (linear)",
         f"{_f(p['independent'], 2)} (linear: {_f(p['linear'], 2)})", _f(p["mujoco"], 2),
         period_words,
         "equation (1) moves in x, not along the track (no arc-length factor 1 + h'^2, which lengthens wide swings), and has no"
         " rolling inertia, pitch inertia or wheel offset; the linear period is the small-amplitude limit"),
        *[(f"first turning point from x = {c['release']:.2f}", f"mirror {_f(2 * terrain.X_BOTTOM - c['release'], 4)}",
           f"{_f(c['independent_turning_points'][0], 4)}; given MuJoCo's loss {_f(c['independent_given_loss'], 4)}",
           _f(c["mujoco_turning_points"][0], 4),
           f"{words}; given MuJoCo's loss it is {abs(c['mujoco_turning_points'][0] - c['independent_given_loss']):.4f}, which"
           " checks only that the two potentials agree (the loss is MuJoCo's own)",
           f"MuJoCo lost {c['mujoco_energy_lost_per_swing'][0]:.3f} J/kg on the way, the independent model nothing")
          for c, (_, words) in zip(coasts, turns, strict=True)],
        *[(f"energy lost per half swing from x = {c['release']:.2f}, J/kg", "0",
           f"0 (drift {c['independent_energy_drift']:.1e})",
           ", ".join(_f(e) for e in c["mujoco_energy_lost_per_swing"]),
           f"as C_rr: {c['equivalent_rolling_resistance']:.4f}",
           "heightfield contacts (below)")
          for c in coasts],
        ("stall point, full throttle from the bottom, paper x", _f(st["equation_1"]), _f(st["independent"]),
         _f(st["mujoco"]), stall_words,
         "equation (1) pulls back with g tan(theta), a body on a slope with g sin(theta); MuJoCo loses energy to slip"),
        (f"stall point, motor=\"dc\" (free speed {terrain.DC_FREE_SPEED:g} rad/s), paper x", "(no motor model)",
         _f(dc["independent"]), _f(dc["mujoco"]), dc_words,
         "the hopping front axle spins fast, and the dc motor's torque falls with the axles' mean speed: slip costs"
         " traction here (the candidate v2 below agrees within "
         f"{abs(data['candidates'][1]['dc_stall'] - dc['independent']):.3f})"),
        ("full-throttle escape threshold, thrust / weight", f"work-energy {_f(th['work_energy'])}", _f(th["independent"]),
         _f(th["mujoco"]), threshold_words,
         "work-energy moves a point along the profile; the rover's motor also works on its pitch and its wheels ride the offset curve"),
        ("flip: full-throttle thrust / weight", "none (a point mass)",
         f"front pair unloaded from {_f(lift['thrust'])} (at x = {_f(lift['front_x'])})",
         f"flips at {', '.join(f'{t:.2f}' for t in flips)}" + (f"; escapes at {', '.join(f'{t:.2f}' for t in kept)}" if kept else ""),
         "not a like quantity", "a pair of wheels leaving the ground is needed for a flip, not enough: see below"),
    ]
    table = ["| quantity | equation (1) | independent model | MuJoCo | agreement | why they differ |",
             "|---|---|---|---|---|---|"]
    table += ["| " + " | ".join(row) + " |" for row in rows]
    diss = data["dissipation"]
    rover = data["rover"]
    return "\n".join([
        "# Validation: MuJoCo's rover against an independent rolling model",
        "",
        "Generated by `selfrescue_mj.experiments.validation.run_validation` from `docs/data/validation.json`"
        f" (mujoco {data['mujoco']}); do not edit by hand.",
        "",
        "## The independent model",
        "",
        "A rigid planar vehicle rolling without slip on the smooth profile y = h(x) (the pit's"
        " `terrain.pit_height` times S), both axles always in contact, tyres rigid, no drag: one degree of"
        " freedom, written as a Lagrangian (chassis + two axles, each wheel's spin tied to its centre's speed"
        " along the offset curve) and integrated with scipy's `solve_ivp` (DOP853). Its parameters are read"
        f" from the compiled MuJoCo model: chassis {rover['chassis_mass']} kg, pitch inertia"
        f" {rover['chassis_pitch_inertia']} kg m^2, axles {rover['axle_mass']} kg with spin inertia"
        f" {rover['axle_spin_inertia']} kg m^2, wheel radius {rover['wheel_radius']} m, axles at x ="
        f" {rover['rear_axle'][0]} and {rover['front_axle'][0]} m, centre of mass at {rover['chassis_com']},"
        f" stall torque {rover['stall_torque']} N m. The equations are in the module's docstring. Both"
        " models start from rest at the same paper x (MuJoCo through `reset(options={\"x\": x0})`), and"
        " MuJoCo's turning points are read every substep (parabolic interpolation). A *half swing* runs"
        " from one turning point to the next.",
        "",
        "## Fidelity table",
        "",
        *table,
        "",
        "## Where MuJoCo loses energy",
        "",
        "The contact forces' work on the tyres, summed every substep (`contact_dissipation`), J/kg:",
        "",
        "| run | motor's work | mechanical energy gained | tyres, normal direction | tyres, slip | other contacts | two contacts on a tyre |",
        "|---|---|---|---|---|---|---|",
        *[f"| {name.replace('_', ' ')} | {_f(d['motor_work'], 2)} | {_f(d['energy_change'], 2)} | {_f(d['normal'], 2)} |"
          f" {_f(d['tangential'], 2)} | {_f(d['elsewhere'], 2)} | {d['two_contact_share']:.0%} of substeps |"
          for name, d in diss.items()],
        "",
        f"(coasting: {DISSIPATION_SECONDS['coasting']:g} s from x = 0 at rest, "
        + (f"past the first turning point (at {first_turn:.2f} s)" if DISSIPATION_SECONDS["coasting"] > first_turn
           else f"short of the first turning point (at {first_turn:.2f} s)")
        + f"; full throttle: {DISSIPATION_SECONDS['full_throttle']:g} s from the bottom; rocking: push along the motion from the"
        f" bottom, for at most {DISSIPATION_SECONDS['rocking']:g} s, to the goal.) The columns leave unattributed "
        + ", ".join(f"{_residual(d):.2f} J/kg of {name.replace('_', ' ')}'s {d['energy_change']:+.2f}" for name, d in diss.items())
        + ": force times end-of-substep velocity is not exactly each substep's impulse's work, one candidate for it that"
        " this page does not measure.",
        "",
        "* **Coasting**: the loss is in the tyres' normal direction, at the heightfield's prism edges"
        f" (a tyre touches two prisms in {diss['coasting']['two_contact_share']:.0%} of substeps and the"
        " extra contact's tilted normal makes the soft contact bounce and damp)"
        + (", none in slip" if abs(diss["coasting"]["tangential"]) < 0.01 * abs(diss["coasting"]["normal"]) else "")
        + ". As a C_rr it is "
        + ", ".join(f"{c['equivalent_rolling_resistance']:.4f} from x = {c['release']:.2f}" for c in coasts)
        + (": it grows with the swing, so no constant coefficient reproduces it." if rr_grows else ".")
        + " Finer heightfield columns (env option `column_refine`)"
        f" lose more, not less: from x = {COAST_RELEASES[-1]:.2f} to the first turning point "
        + ", ".join(f"{v:.2f} J/kg at {terrain.PIT_COLUMN_SPACING * terrain.DEFAULT_SCALE * 100 / int(k):g} cm columns"
                    for k, v in data["facet_losses"].items())
        + ": more edges, more snags, so no finer heightfield removes the loss.",
        "* **Under throttle** the tyres' loss is slip: the stiff, lightly damped tyres (solref"
        f" {data['tyre_solref'][0]:g} {data['tyre_solref'][1]:g}, damping ratio"
        f" {-data['tyre_solref'][1] / (2 * math.sqrt(-data['tyre_solref'][0])):.2f}) hop off the prism edges, the unloaded axle spins up under the motor's torque"
        " (the tendon splits the torque equally, whatever each axle's grip), and lands sliding. At full"
        f" throttle {-diss['full_throttle']['tangential'] / diss['full_throttle']['motor_work']:.0%} of the"
        " motor's work becomes slip heat" + (", though traction, capped by friction times load, still carries the rover to"
                                              " within the stall's tolerance of the rigid model's stall point." if stall_ok else "."),
        "* **Rocking out**, past the steepest point the front axle leaves the ground and the ideal motor"
        f" spins it up without bound ({diss['rocking']['fastest_axle']:.0f} rad/s by the goal line; the wheels' spin energy is"
        " not measured here). `motor=\"dc\"` bounds the wheel speed at `motor_free_speed`.",
        "",
        "## A candidate v2",
        "",
        "The slip under throttle starts with wheel hop, which the tyres' light damping lets ring."
        " The same measures for PitEscape-v1 and for v1 with "
        + ", ".join(f"`{k}={v:g}`" for k, v in data["candidates"][1]["physics"].items())
        + " (`pit_escape.V2_CANDIDATE`, not registered):",
        "",
        "| rover | rocking escape, decisions | stall x | dc stall x | escape threshold | slip share of full throttle's work |"
        " loss from x = 0 to the first turning point, J/kg | flips at full throttle (scanned "
        f"{CANDIDATE_FLIP_SCAN[0]:.2f} to {CANDIDATE_FLIP_SCAN[-1]:.2f} in steps of {CANDIDATE_FLIP_SCAN[1] - CANDIDATE_FLIP_SCAN[0]:.2f}) |",
        "|---|---|---|---|---|---|---|---|",
        *[f"| {'v1' if not c['physics'] else ', '.join(f'{k}={v:g}' for k, v in c['physics'].items())} |"
          f" {c['rocking_escape']} | {_f(c['stall'], 4)} | {_f(c['dc_stall'], 4)} | {_f(c['threshold'])} | {c['slip_share']:.0%} |"
          f" {_f(c['coasting_loss'], 2)} | {', '.join(f'{t:.2f}' for t in c['flips']) or 'none'} |"
          for c in data["candidates"]],
        "",
        f"Beside the independent model (stall {_f(st['independent'], 4)}, dc stall {_f(dc['independent'], 4)},"
        f" threshold {_f(th['independent'])},"
        f" a wheel pair lifting from {_f(lift['thrust'])}), the better-damped tyres " + _candidate_words(data)
        + f"; coasting loses {data['candidates'][1]['coasting_loss'] / data['candidates'][0]['coasting_loss']:.2f} times v1's."
        " Registering it is a maintainer's decision: it changes every rover run's physics.",
        "",
        "## Reading the table",
        "",
        (f"* The period agrees within {agree['period']:.0%}: masses, inertias and the profile are the same in"
         " both models." if period_ok else f"* The period differs by {period_error:.2%}, beyond its {agree['period']:.0%}."),
        "* Turning points: " + "; ".join(f"from x = {c['release']:.2f} {'within' if ok else 'outside'} {agree['turning_point']:g}"
                                         for c, (ok, _) in zip(coasts, turns, strict=True))
        + ". MuJoCo's fall short of the independent model's by the energy it loses per half swing, the independent model"
        " keeping its energy to the printed drift.",
        "* " + _stall_threshold_words(stall_ok, threshold_ok, agree)
        + (" The rigid model's motor works on the pitch (the chassis tilts nose up as it climbs, and the reaction"
           f" torque does work on it), so it needs less thrust than work and energy along the profile say ({_f(th['independent'])}"
           f" against {_f(th['work_energy'])})." if th["independent"] < th["work_energy"] else
           f" The rigid model needs no less thrust than work and energy along the profile say ({_f(th['independent'])} against"
           f" {_f(th['work_energy'])}): the motor's work on the pitch does not lower its threshold."),
        f"* Flip: in the independent model the front pair's load first reaches zero at thrust {_f(lift['thrust'])}"
        f" near the crest (x = {_f(lift['front_x'])}, the convex part, where speed squared times curvature"
        " approaches g cos(theta) and the motor's reaction lifts the nose). In MuJoCo the tyres hop at the prism edges"
        " (the energy accounting above), and whether a lifted rover turns over before it lands is a question of the"
        " bounce: " + (f"MuJoCo flips at {', '.join(f'{t:.2f}' for t in flips)}" + (
            f" and, above the first flip, escapes at {', '.join(f'{t:.2f}' for t in kept)}" if kept else "")
            if flips else "MuJoCo flips at none of the scanned thrusts")
        + ". The rigid model cannot follow a rover with a wheel pair in the air, so "
        + ("the two agree only that no flip is possible below the lift thrust." if not flips or min(flips) >= lift["thrust"] else
           f"they disagree even below the lift thrust: MuJoCo flips at {min(flips):.2f}, where the rigid model keeps every wheel down."),
        "",
    ])
