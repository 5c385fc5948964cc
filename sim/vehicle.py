"""PyBullet model of N quadrotors of one airframe in one DIRECT-mode world: physics only.

No reward, no target: `QuadrotorWorld` takes PWM commands and returns rigid-body state.
Vehicles do not collide with each other (collision filter groups), only with the ground.

Forces: each rotor's thrust acts along the body z axis at the rotor. We apply the equivalent
wrench per vehicle and physics step, in the link frame so it turns with the body inside a
control period: one force (sum of thrusts, through the centre of mass) and one torque (the
rotor moments plus the reaction torques). That is 2 calls per vehicle per physics step instead
of 5; `force_model="per_rotor"` keeps the plain way for comparison (see README for the measured
trajectory difference). An airframe with linear drag or angular damping (PX4's SIH) folds them
into that force and torque: they need the velocity and attitude of every physics step, two
reads per vehicle, and the four calls replace seven. The vehicle's numbers are an `Airframe`
(`airframes/NAME.toml`); the default is the thesis's AR.Drone 2.0.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from itertools import chain, repeat
from operator import itemgetter

import numpy as np

from quadpilot.sim import constants as C
from quadpilot.sim.airframe import Airframe, as_airframe, default_airframe
from quadpilot.sim.bullet import bullet
from quadpilot.sim.contract import LAYOUTS
from quadpilot.sim.fixed_order import matmul

FORCE_MODELS = ("wrench", "per_rotor")


@dataclass(frozen=True)
class VehicleParams:
    """Per-world vehicle parameters: an airframe (default: the thesis's AR.Drone 2.0) and what a
    run changes on it. Mass, motor lag and drag left None are the airframe's."""

    mass_kg: float | None = None
    thrust_gain: float = 1.0
    """Multiplies the airframe's thrust curve (1.0 = nominal; used by domain randomisation)."""
    motor_time_constant_s: float | None = None
    linear_drag: float | None = None
    motor_efficiency: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """Per motor, times its thrust (0.8: a worn motor or a chipped propeller), on top of the
    gain."""
    airframe: Airframe = field(default_factory=default_airframe)

    def __post_init__(self):
        # Checkpoints store the task as plain JSON-like data: dicts and lists back to their types.
        af = as_airframe(self.airframe)
        object.__setattr__(self, "airframe", af)
        own_values = (("mass_kg", af.mass_kg), ("motor_time_constant_s", af.motor_time_constant_s),
                      ("linear_drag", af.linear_drag_n_per_m_s))
        for name, own in own_values:
            if getattr(self, name) is None:
                object.__setattr__(self, name, own)
        object.__setattr__(self, "motor_efficiency", tuple(float(v) for v in self.motor_efficiency))
        eff = self.motor_efficiency
        if len(eff) != 4 or not all(0.0 < e <= 1.0 for e in eff):
            raise ValueError(f"motor_efficiency takes 4 values in (0, 1], got {eff}")


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges of the per-vehicle perturbations drawn (uniformly) at every episode start.

    Defaults are our choice, sized to what is uncertain on a real AR.Drone 2.0 (reasons per
    field); `sim.vec_env.TaskConfig(domain_rand=DomainRandomization())` turns them on.
    """

    mass_scale: tuple[float, float] = (0.85, 1.15)
    """Times the nominal mass (inertia scales with it). Outdoor vs indoor hull and a battery swap
    change the AR.Drone's 420 g by about +-10 % (Parrot: 380 g / 420 g hulls)."""
    thrust_gain: tuple[float, float] = (0.9, 1.1)
    """Times the thesis thrust curve (eq. 4.1): propeller wear and battery voltage sag; the curve
    was fitted to one vehicle's measurements, +-10 % covers the fit and unit-to-unit spread."""
    motor_time_constant_s: tuple[float, float] = (0.0, 0.05)
    """First-order motor lag added to the airframe's own: the thesis model has none; AR.Drone
    motors are roughly 0.03-0.05 s (on an airframe that has one, the extra stands for the
    latency of the loop it flies in)."""
    noise_pos_m: tuple[float, float] = (0.0, 0.01)
    """Std of Gaussian noise on the position error: up to 1 cm (motion capture is ~1 mm, UWB
    ~1 dm)."""
    noise_rot: tuple[float, float] = (0.0, 0.01)
    """Std of noise on each rotation-matrix entry: about 0.6 degree of attitude-estimate error."""
    noise_lin_vel_m_s: tuple[float, float] = (0.0, 0.05)
    """Std of noise on the linear velocity (differentiated positions are noisy)."""
    noise_ang_vel_rad_s: tuple[float, float] = (0.0, 0.05)
    """Std of noise on the angular velocity: MEMS gyro noise density times the 20 Hz bandwidth."""
    wind_n: tuple[float, float] = (0.0, 0.0)
    """Magnitude of a constant horizontal force (steady wind) in N, in a uniformly drawn direction.
    Off here, so the robustness test stays a test of model error; DISTURBANCES turns it on."""

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ValueError(
                    f"domain randomisation {name} must be a range 0 <= lo <= hi, got {(lo, hi)}"
                )
            object.__setattr__(self, name, (float(lo), float(hi)))  # lists from JSON -> tuples

    def draw(self, rng: np.random.Generator) -> tuple[float, float, float, np.ndarray, np.ndarray]:
        """-> (mass scale, thrust gain, motor time constant, noise std per base-observation float,
        world wind force (3,) in N)."""
        def u(r):
            return float(rng.uniform(*r))

        mass, gain, tau = u(self.mass_scale), u(self.thrust_gain), u(self.motor_time_constant_s)
        std = {"pos_error": u(self.noise_pos_m), "rotation": u(self.noise_rot),
               "lin_vel": u(self.noise_lin_vel_m_s), "ang_vel": u(self.noise_ang_vel_rad_s)}
        base = LAYOUTS["base"]
        noise = np.repeat([std[f.name] for f in base], [f.size for f in base])
        wind = np.zeros(3)
        if self.wind_n[1] > 0:  # drawn only when on, so windless randomisations keep their streams
            heading, strength = rng.uniform(0.0, 2 * math.pi), u(self.wind_n)
            wind[:2] = strength * math.cos(heading), strength * math.sin(heading)
        return mass, gain, tau, noise, wind


DISTURBANCES = DomainRandomization(
    mass_scale=(0.9, 1.1), thrust_gain=(0.9, 1.1), motor_time_constant_s=(0.0, 0.0),
    noise_pos_m=(0.0, 0.0), noise_rot=(0.0, 0.0), noise_lin_vel_m_s=(0.0, 0.0),
    noise_ang_vel_rad_s=(0.0, 0.0), wind_n=(0.0, 0.25))
"""Constant per-episode disturbances only (payload, thrust gain, steady wind up to 0.25 N, about
3.5 degrees of lean): what an integrator is for. The integral-observation variant trains against
them; the nominal simulator has no constant offset for an integral to learn to remove (trained
nominally, with the earlier plain integrator, its policies had a z integral time of about 50 s
and did not beat the base layout)."""


def covering(*randomizations: DomainRandomization) -> DomainRandomization:
    """The smallest randomisation whose every range covers the same range of each argument: with
    `DomainRandomization()` and DISTURBANCES, the fleet's model error plus the steady wind."""
    names = DomainRandomization.__dataclass_fields__
    ranges = {n: [getattr(r, n) for r in randomizations] for n in names}
    return DomainRandomization(**{n: (min(lo for lo, _ in rs), max(hi for _, hi in rs))
                                  for n, rs in ranges.items()})


def check_rates(physics_hz: int, control_hz: int) -> int:
    """Physics steps per control step; raises unless the control period is an exact multiple."""
    if not (isinstance(physics_hz, int) and physics_hz > 0):
        raise ValueError(f"physics_hz must be a positive integer, got {physics_hz!r}")
    if not (isinstance(control_hz, int) and control_hz > 0):
        raise ValueError(f"control_hz must be a positive integer, got {control_hz!r}")
    if physics_hz % control_hz:
        raise ValueError(
            f"control_hz={control_hz} does not divide physics_hz={physics_hz}: the control period "
            "must be an exact multiple of the physics step")
    return physics_hz // control_hz


# Entry k of a row-major rotation matrix is BASE[k] + S1[k] * 2 q_i q_j + S2[k] * 2 q_i' q_j' for
# the quaternion (x, y, z, w) products named by I1[k] and I2[k] (index 4 i + j): the matrix of
# observation.quaternion_to_rotation in four array operations instead of twenty, for the physics
# step. Not a replacement for it: the two round differently, and quaternion_to_rotation's order
# is the one the observations, their recorded flights and the PX4 module's C conversion follow.
_X, _Y, _Z, _W = 0, 1, 2, 3
_I1 = np.array([4 * i + j for i, j in ((_Y, _Y), (_X, _Y), (_X, _Z), (_X, _Y), (_X, _X), (_Y, _Z),
                                       (_X, _Z), (_Y, _Z), (_X, _X))])
_I2 = np.array([4 * i + j for i, j in ((_Z, _Z), (_W, _Z), (_W, _Y), (_W, _Z), (_Z, _Z), (_W, _X),
                                       (_W, _Y), (_W, _X), (_Y, _Y))])
_S1 = np.array([-1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, -1.0])
_S2 = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, -1.0, -1.0, 1.0, -1.0])
_BASE = np.eye(3).ravel()


def rotation_matrices(quat_xyzw: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) -> (N, 3, 3) body-to-world rotation matrices."""
    products = (quat_xyzw[:, :, None] * (2.0 * quat_xyzw)[:, None, :]).reshape(-1, 16)
    return (_BASE + _S1 * products[:, _I1] + _S2 * products[:, _I2]).reshape(-1, 3, 3)


def each(call, *args) -> None:
    """call(*row) for every row of the argument iterables, without a Python-level loop (map in C:
    PyBullet's per-body calls are the simulator's inner loop)."""
    deque(map(call, *args), maxlen=0)


class QuadrotorWorld:
    """N quadrotors in one PyBullet world, stepped together at the control rate."""

    def __init__(self, n: int = 1, physics_hz: int = C.PHYSICS_HZ, control_hz: int = C.CONTROL_HZ,
                 params: VehicleParams = VehicleParams(), force_model: str = "wrench"):
        p = bullet()
        if n < 1:
            raise ValueError(f"n (vehicle count) must be >= 1, got {n}")
        if force_model not in FORCE_MODELS:
            raise ValueError(f"force_model must be one of {FORCE_MODELS}, got {force_model!r}")
        if params.motor_time_constant_s < 0 or params.linear_drag < 0 or params.mass_kg <= 0:
            raise ValueError(f"vehicle params must be non-negative (mass > 0), got {params}")
        self.n = n
        self.substeps = check_rates(physics_hz, control_hz)
        self.dt_physics = 1.0 / physics_hz
        self.dt_control = 1.0 / control_hz
        self.params = params
        self.force_model = force_model
        self.airframe = af = params.airframe
        self.cid = p.connect(p.DIRECT)
        cid = self.cid
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -C.GRAVITY, physicsClientId=cid)
        p.setTimeStep(self.dt_physics, physicsClientId=cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        ground_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        self.ground = p.createMultiBody(0, ground_shape, physicsClientId=cid)
        p.setCollisionFilterGroupMask(self.ground, -1, 1, 2, physicsClientId=cid)
        hull = p.createCollisionShape(p.GEOM_BOX, halfExtents=af.hull_half_extents_m,
                                      physicsClientId=cid)
        self.bodies = []
        for i in range(n):
            b = p.createMultiBody(params.mass_kg, hull, basePosition=(3.0 * i, 0, 1.0),
                                  physicsClientId=cid)
            # PyBullet's default damping (0.04) would act as hidden drag: switch it off.
            p.changeDynamics(b, -1, localInertiaDiagonal=af.inertia_kg_m2, linearDamping=0.0,
                             angularDamping=0.0, physicsClientId=cid)
            p.setCollisionFilterGroupMask(b, -1, 2, 1, physicsClientId=cid)  # ground only
            self.bodies.append(b)
        self._torque_per_thrust = af.torque_per_thrust()  # (4, 3)
        self._rotors = [tuple(r) for r in af.rotor_positions_m]
        # Per-vehicle copies of the parameters: domain randomisation changes them per episode.
        self.mass = np.full(n, float(params.mass_kg))
        self.thrust_gain = np.full((n, 1), float(params.thrust_gain))
        self.motor_efficiency = np.tile(np.array(params.motor_efficiency), (n, 1))  # (n, 4)
        self._lag_alpha = np.full((n, 1), self._alpha(params.motor_time_constant_s))
        self.wind = np.zeros((n, 3))
        drag, spin_drag = params.linear_drag, af.angular_drag_nm_per_rad_s
        self._folded = force_model == "wrench" and (drag > 0 or spin_drag > 0)
        self._damping = np.array([[-drag], [-spin_drag]])  # times (v, omega) per vehicle
        self._rows = None  # _push_rotors: the rotor values as lists for PyBullet
        self.motor_pwm = np.zeros((n, 4))
        self.position = np.zeros((n, 3))
        self.quaternion = np.zeros((n, 4))
        self.lin_vel = np.zeros((n, 3))
        self.ang_vel = np.zeros((n, 3))

    def _alpha(self, tau: float) -> float:
        return 1.0 if tau == 0 else 1.0 - math.exp(-self.dt_physics / tau)

    def set_vehicle(self, i: int, mass_kg: float, thrust_gain: float, motor_time_constant_s: float,
                    wind_n=(0.0, 0.0, 0.0)) -> None:
        """Give vehicle i its own mass (inertia scaled with it), thrust gain, motor lag and a
        constant world-frame force on its centre of mass (wind, N)."""
        p = bullet()
        if mass_kg <= 0 or thrust_gain <= 0 or motor_time_constant_s < 0:
            raise ValueError(f"vehicle {i}: mass and thrust gain must be > 0 and the lag >= 0")
        scale = mass_kg / self.airframe.mass_kg
        p.changeDynamics(
            self.bodies[i], -1, mass=mass_kg,
            localInertiaDiagonal=[scale * v for v in self.airframe.inertia_kg_m2],
            physicsClientId=self.cid
        )
        self.mass[i] = mass_kg
        self.thrust_gain[i] = thrust_gain
        self._lag_alpha[i] = self._alpha(motor_time_constant_s)
        self.wind[i] = wind_n

    # -- state -------------------------------------------------------------------------------
    def reset_vehicle(self, i: int, position, quaternion_xyzw, lin_vel=(0, 0, 0),
                      ang_vel=(0, 0, 0), motor_pwm: float | None = None) -> None:
        """Place vehicle i (no world reload: two PyBullet calls)."""
        p = bullet()
        b, cid = self.bodies[i], self.cid
        p.resetBasePositionAndOrientation(b, position, quaternion_xyzw, physicsClientId=cid)
        p.resetBaseVelocity(b, lin_vel, ang_vel, physicsClientId=cid)
        if motor_pwm is None:
            # The gain scales the whole thrust curve: hover needs T(pwm) = m g / (4 gain); with
            # unequal motors, start from the mean gain (the controller balances the rest).
            gain = self.thrust_gain[i, 0] * self.motor_efficiency[i].mean()
            motor_pwm = (self.airframe.hover_pwm(self.mass[i] / gain, C.GRAVITY) if gain > 0
                         else self.airframe.pwm_range_percent[0])
        self.motor_pwm[i] = motor_pwm
        self.position[i] = position
        self.quaternion[i] = quaternion_xyzw
        self.lin_vel[i] = lin_vel
        self.ang_vel[i] = ang_vel

    def read_state(self) -> None:
        """Refresh position, quaternion (x, y, z, w) and world-frame velocities from PyBullet."""
        p, n, cid = bullet(), self.n, repeat(self.cid)
        poses = np.fromiter(chain.from_iterable(chain.from_iterable(
            map(p.getBasePositionAndOrientation, self.bodies, cid))), float, 7 * n).reshape(n, 7)
        vels = np.fromiter(chain.from_iterable(chain.from_iterable(
            map(p.getBaseVelocity, self.bodies, cid))), float, 6 * n).reshape(n, 6)
        self.position[:], self.quaternion[:] = poses[:, :3], poses[:, 3:]
        self.lin_vel[:], self.ang_vel[:] = vels[:, :3], vels[:, 3:]

    # -- dynamics ----------------------------------------------------------------------------
    def step(self, pwm_cmd: np.ndarray) -> None:
        """Hold the commanded PWM (N, 4) for one control period, then read the state."""
        p = bullet()
        pwm_cmd = np.asarray(pwm_cmd, dtype=np.float64).reshape(self.n, 4)
        if not np.isfinite(pwm_cmd).all():
            raise ValueError("non-finite PWM never reaches the physics (see vec_env.flown_pwm)")
        pwm_cmd = np.clip(pwm_cmd, *self.airframe.pwm_range_percent)
        lagged = bool((self._lag_alpha < 1.0).any())
        gain = self.thrust_gain * self.motor_efficiency
        push = self._push_folded if self._folded else self._push_rotors
        for k in range(self.substeps):
            if lagged or k == 0:
                thrust, wrench = self._rotor_wrench(pwm_cmd, gain, lagged)
            push(thrust, wrench)
            p.stepSimulation(physicsClientId=self.cid)
        self.read_state()

    def _rotor_wrench(self, pwm_cmd: np.ndarray, gain: np.ndarray,
                      lagged: bool) -> tuple[np.ndarray, np.ndarray]:
        """(thrust per rotor (N, 4), body torque (N, 3)) after one physics step of motor lag."""
        alpha = self._lag_alpha
        if lagged:  # alpha == 1 (no lag) must follow the command exactly, not within rounding
            self.motor_pwm = np.where(
                alpha < 1.0, self.motor_pwm + alpha * (pwm_cmd - self.motor_pwm), pwm_cmd
            )
        else:
            self.motor_pwm[:] = pwm_cmd
        thrust = gain * self.airframe.thrust_newtons(self.motor_pwm)  # (N, 4)
        self._rows = None  # the lists _push_rotors makes of them, once per new value
        return thrust, matmul(thrust, self._torque_per_thrust)

    def _push_rotors(self, thrust: np.ndarray, wrench: np.ndarray) -> None:
        """The rotor forces as one link-frame force and torque per vehicle (or, per_rotor, one
        force per rotor); then wind and drag at the centre of mass, and angular damping, each
        with PyBullet calls of its own (an airframe with neither drag nor damping: the wind)."""
        p = bullet()
        cid, frame = repeat(self.cid), repeat(p.LINK_FRAME)
        if self._rows is None:
            self._rows = thrust.sum(axis=1).tolist(), wrench.tolist(), thrust.tolist()
        totals, torques, thrusts = self._rows
        if self.force_model == "wrench":
            each(p.applyExternalForce, self.bodies, repeat(-1), ((0.0, 0.0, f) for f in totals),
                 repeat((0.0, 0.0, 0.0)), frame, cid)
            each(p.applyExternalTorque, self.bodies, repeat(-1), torques, frame, cid)
        else:
            for b, t, th in zip(self.bodies, torques, thrusts):
                for r, tk in zip(self._rotors, th):
                    p.applyExternalForce(b, -1, (0.0, 0.0, tk), r, p.LINK_FRAME,
                                         physicsClientId=self.cid)
                p.applyExternalTorque(b, -1, (0.0, 0.0, t[2]), p.LINK_FRAME,
                                      physicsClientId=self.cid)
        drag = self.params.linear_drag
        if drag > 0 or self.wind.any():
            self._push_centres(drag)
        spin_drag = self.airframe.angular_drag_nm_per_rad_s
        if spin_drag > 0:
            self._damp_rotation(spin_drag)

    def _push_folded(self, thrust: np.ndarray, wrench: np.ndarray) -> None:
        """The rotor wrench plus wind, linear drag and angular damping as one force through the
        centre of mass and one torque, in the link frame: per vehicle two reads (pose, velocity)
        and two applications instead of seven calls. The world-frame terms (wind - drag*v,
        -spin_drag*omega) are turned into the body frame with the quaternion read here;
        PyBullet turns them back (the sums round differently from separate calls)."""
        p, n = bullet(), self.n
        cid, frame = repeat(self.cid), repeat(p.LINK_FRAME)
        quats = map(itemgetter(1), map(p.getBasePositionAndOrientation, self.bodies, cid))
        quat = np.fromiter(chain.from_iterable(quats), float, 4 * n).reshape(n, 4)
        vels = chain.from_iterable(map(p.getBaseVelocity, self.bodies, cid))
        world = np.fromiter(chain.from_iterable(vels), float, 6 * n).reshape(n, 2, 3)  # v, omega
        world *= self._damping
        world[:, 0] += self.wind
        body = matmul(world, rotation_matrices(quat))  # row n: (R_n^T f, R_n^T tau)
        body[:, 0, 2] += thrust.sum(axis=1)
        body[:, 1] += wrench
        each(p.applyExternalForce, self.bodies, repeat(-1), body[:, 0].tolist(),
             repeat((0.0, 0.0, 0.0)), frame, cid)
        each(p.applyExternalTorque, self.bodies, repeat(-1), body[:, 1].tolist(), frame, cid)

    def _push_centres(self, drag: float) -> None:
        """Wind minus linear drag, a world-frame force at each centre of mass. PyBullet takes a
        WORLD_FRAME force's point in world coordinates: the origin would add a torque."""
        p = bullet()
        cid, pose, vel = self.cid, p.getBasePositionAndOrientation, p.getBaseVelocity
        for b, w in zip(self.bodies, self.wind):
            v = vel(b, physicsClientId=cid)[0] if drag > 0 else (0.0, 0.0, 0.0)
            f = (w[0] - drag * v[0], w[1] - drag * v[1], w[2] - drag * v[2])
            p.applyExternalForce(
                b, -1, f, pose(b, physicsClientId=cid)[0], p.WORLD_FRAME, physicsClientId=cid
            )

    def _damp_rotation(self, k: float) -> None:
        """Isotropic angular damping, the torque -k*omega (the same in the body and the world
        frame: applied in the world frame, where PyBullet reports omega)."""
        p = bullet()
        cid, vel = self.cid, p.getBaseVelocity
        for b in self.bodies:
            w = vel(b, physicsClientId=cid)[1]
            p.applyExternalTorque(b, -1, (-k * w[0], -k * w[1], -k * w[2]), p.WORLD_FRAME,
                                  physicsClientId=cid)

    def close(self) -> None:
        p = bullet()
        if self.cid is not None and p.isConnected(self.cid):
            p.disconnect(self.cid)
        self.cid = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
