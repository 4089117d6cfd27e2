"""The named scenarios of ``wrenchid simulate``.

=================  ==============================================================================
scenario           what happens
=================  ==============================================================================
hover              the Hummingbird holds 1 m altitude for 10 s
wall               Fig. 12: the Hummingbird flies at 1 m/s (``speed``) into a polycarbonate wall
                   at x = 1 m and reacts with ``reaction`` (none, stop, bounce, admittance,
                   impedance)
block              Fig. 18: the same flight into a polystyrene block, with the experiment's
                   heavily filtered estimate (K_I = 3 s⁻¹), 0.6 N threshold and d_v = 0.5 N·s/m
                   impedance reflex (``reaction``, ``speed`` as for wall)
collision          a collision that ``wrenchid replay`` found (``event``: a run.json event with
                   its onset state and isolated plane), re-flown with ``reaction``
multi-collision    Fig. 20: take-off, a waypoint flight that hits a wall three times with
                   equilibrium-bounce reflexes, two pushes by a "human" in hover, landing
load               Fig. 17: a 100 g load is hung under the hovering vehicle at t = 2 s; the
                   position law is the impedance (22) with virtual mass ``virtual_mass``
wind-wall          hover in turbulent wind with a 1 − cos gust, then a collision with a wall
                   (bounce reflex): the high-pass detector must separate the two
takeoff-landing    motors armed on the ground, take-off to 1 m, hover, landing, disarm
ft-stand           Table IV: the coaxial hexacopter bolted to a six-axis F/T sensor, motors swept
                   through steps and ramps; commanded and measured speeds, currents, F/T wrench
excitation         the coaxial hexacopter in free flight following a multi-sine reference in
                   x, y, z and yaw, for the inertia and CoG fit
bounce             the Hummingbird at 0.8 m/s (``speed``) into a polycarbonate wall with no
                   reaction: it bounces off and hits it again, several times 0.6-0.8 s apart
payload            hover; a payload (``load_mass``, 1 N of weight) hung at ``attach`` from 3 s to
                   7 s, under the body origin or off it (a CoG offset)
fast               free flight with dashes at 4 m/s (``speed``) under the vehicle's drag
=================  ==============================================================================

The last three are in :mod:`wrenchid.sim.detection_scenarios`.

Each builder returns a :class:`~wrenchid.sim.runner.Scenario`; :func:`build` picks one by name.
The flight scenarios default to the Hummingbird of Table III, the stand and excitation scenarios
to the coaxial hexacopter of Table IV (``datasets/vehicles``); any vehicle file can be given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY, quat_to_matrix
from wrenchid.sim.contact import POLYCARBONATE, POLYSTYRENE, ContactMaterial, Plane
from wrenchid.sim.control import CascadedController, Impedance
from wrenchid.sim.detection_scenarios import bounce, fast, payload
from wrenchid.sim.faults import LOG_KINDS, nominal_thrust_max, with_rotor_efficiency
from wrenchid.sim.forces import AppliedForce
from wrenchid.sim.interface import ControlInput, Controller, ControlOutput
from wrenchid.sim.physics import contact_points
from wrenchid.sim.reflex import REACTIONS, fig12_impedance
from wrenchid.sim.runner import Scenario
from wrenchid.sim.scenario_parts import cascade as _cascade
from wrenchid.sim.scenario_parts import common as _common
from wrenchid.sim.scenario_parts import front as _front
from wrenchid.sim.scenario_parts import half_height as _half_height
from wrenchid.sim.scenario_parts import landed_z as _landed_z
from wrenchid.sim.scenario_parts import online_estimator as _estimator
from wrenchid.sim.scenario_parts import reflex as _reflex
from wrenchid.sim.sensors import SensorSuite
from wrenchid.sim.trajectory import Trajectory, Waypoint
from wrenchid.sim.wind import Gust, WindModel
from wrenchid.vehicle import Vehicle, load_vehicle

__all__ = [
    "DEFAULT_VEHICLES",
    "SCENARIOS",
    "VEHICLES_DIR",
    "Armed",
    "build",
    "default_vehicle",
    "stand_vehicle",
]

FloatArray = NDArray[np.float64]

VEHICLES_DIR = Path(__file__).resolve().parents[2] / "datasets" / "vehicles"
"""The bundled vehicle files (Table III Hummingbird, Table IV coaxial hexacopter)."""

DEFAULT_VEHICLES = {
    "hover": "hummingbird", "wall": "hummingbird", "block": "hummingbird",
    "collision": "hummingbird",
    "multi-collision": "hummingbird",
    "load": "hummingbird", "wind-wall": "hummingbird", "takeoff-landing": "hummingbird",
    "ft-stand": "coaxial_hexacopter", "excitation": "coaxial_hexacopter",
    "bounce": "hummingbird", "payload": "hummingbird", "fast": "hummingbird",
}


def default_vehicle(scenario: str) -> Vehicle:
    """The bundled vehicle a scenario uses when none is given."""
    path = VEHICLES_DIR / f"{DEFAULT_VEHICLES[scenario]}.yaml"
    return load_vehicle(path)


def stand_vehicle(vehicle: Vehicle) -> Vehicle:
    """The vehicle with a motor model (8) that can produce every torque its rotors need.

    Table IV gives K_q1 < 0 for both groups; with it, (8) peaks at ``K_q0² / (4 |K_q1|)``
    (0.153 N·m upper, 0.016 N·m lower), below what the Table IV propellers need at hover
    (about 0.12 and 0.075 N·m), so no current could turn the lower propellers at hover speed.
    Where a group's model cannot reach the torque ``k_Q ω²`` at ``speed_max``, this returns the
    vehicle with that group's K_q1 sign flipped (same magnitude), which keeps (8) invertible
    over the whole speed range. Other groups are left untouched.
    """
    out = vehicle
    for name, g in vehicle.propulsion.items():
        if g.k_q0 is None or g.k_q1 is None or g.k_q1 >= 0 or g.k_q is None:
            continue
        w_max = g.speed_max if g.speed_max is not None else 1e4
        peak = g.k_q0**2 / (4.0 * abs(g.k_q1))
        if g.k_q * w_max**2 > peak:
            out = out.with_propulsion(name, k_q1=-g.k_q1)
    return out


class Armed:
    """A controller wrapper for flights that start and end on the ground.

    The motors are off before ``t_arm`` and after ``t_disarm``; outside ``reflex_window`` the
    detector signals are hidden from the inner controller, so that the ground reaction of the
    landed phases (which the detector sees as an external force) does not trigger a collision
    reflex. Flight stacks likewise enable collision reflexes only in flight.

    Args:
        inner: the flight controller.
        t_arm: arming time (s).
        t_disarm: disarming time (s), or None.
        n_rotors: N.
        reflex_window: ``(t_on, t_off)`` (s) in which the detector signals pass, or None for
            always.
    """

    def __init__(self, inner: Controller, t_arm: float, t_disarm: float | None,
                 n_rotors: int, reflex_window: tuple[float, float] | None = None) -> None:
        self.inner = inner
        self.t_arm = t_arm
        self.t_disarm = t_disarm
        self.window = reflex_window
        self._off = ControlOutput(rotor_speed=np.zeros(n_rotors), wrench=np.zeros(6),
                                  reflex="disarmed")

    def reset(self, t: float, position: FloatArray, yaw: float) -> None:
        """Reset the inner controller."""
        self.inner.reset(t, position, yaw)

    def update(self, inp: ControlInput) -> ControlOutput:
        """Motors off outside the armed window, the inner controller inside it."""
        if inp.t < self.t_arm or (self.t_disarm is not None and inp.t >= self.t_disarm):
            return self._off
        w = self.window
        if w is not None and not (w[0] <= inp.t < w[1]) and (inp.cd or inp.cd0 or inp.contact):
            inp = replace(inp, cd=False, cd0=False, contact=False)
        return self.inner.update(inp)


# ---- online estimation and detection -------------------------------------------------------


def _armed(factory: Callable[[Vehicle, float], Controller], t_arm: float,
           t_disarm: float | None, reflex_window: tuple[float, float] | None = None,
           ) -> Callable[[Vehicle, float], Controller]:
    def make(vehicle: Vehicle, dt: float) -> Controller:
        return Armed(factory(vehicle, dt), t_arm, t_disarm, vehicle.n_rotors, reflex_window)

    return make


# ---- the scenarios ---------------------------------------------------------------------------


def hover(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Hold 1 m altitude."""
    return Scenario(
        name="hover", description="hover at 1 m", vehicle=vehicle,
        duration=duration or 10.0, planes=(Plane.floor(),), position=(0.0, 0.0, -1.0),
        reference=Trajectory.hold((0.0, 0.0, -1.0)), controller=_cascade, **_common(vehicle),
    )


def _limit(force_limit: float | None) -> dict[str, Any]:
    """The reflex setting for ``force_limit`` (N): None is the paper's equations (43), (44) as
    printed, without saturation; a number saturates ‖K_r f̂_e‖ there."""
    if force_limit is None:
        return {"force_limit": math.inf}
    if not (isinstance(force_limit, int | float) and math.isfinite(force_limit)
            and force_limit > 0):
        raise ConfigError(f"`force_limit`: expected a positive force (N), got {force_limit!r}",
                          param="force_limit")
    return {"force_limit": float(force_limit)}


def _limit_value(limit: float | None) -> float | None:
    """The force limit for scenario.json: None when there is none."""
    return None if limit is None or not math.isfinite(limit) else float(limit)


def wall(vehicle: Vehicle, duration: float | None = None, reaction: str = "none",
         speed: float = 1.0, wall_x: float = 1.0, force_limit: float | None = None,
         **_: Any) -> Scenario:
    """Fig. 12: fly at ``speed`` into a polycarbonate wall at x = ``wall_x`` and react; the
    amplification reflexes saturate ‖K_r f̂_e‖ at ``force_limit`` (N), not at all by default
    (the figure gives no level)."""
    return _collide(vehicle, "wall", POLYCARBONATE, duration, reaction, speed, wall_x,
                    settings=_limit(force_limit))


FIG18_FORCE_GAIN = 3.0
"""K_I of the force estimate in the Fig. 18 experiment (s⁻¹)."""

FIG18_TORQUE_GAIN = 12.0
"""K_I of the torque estimate in the Fig. 18 experiment (s⁻¹)."""

FIG18_THRESHOLD = 0.6 / (0.55 * GRAVITY)
"""The Fig. 18 collision threshold f_c = 0.6 N as a fraction of the 0.55 kg vehicle's weight."""

FIG18_DAMPING = 0.5
"""d_v of the Fig. 18 impedance reflex (N·s/m)."""


def block(vehicle: Vehicle, duration: float | None = None, reaction: str = "none",
          speed: float = 1.0, wall_x: float = 1.0, force_limit: float | None = None,
          **_: Any) -> Scenario:
    """Fig. 18: the Fig. 12 flight into a polystyrene block, with the experiment's heavily
    filtered estimate (K_I = 3 s⁻¹ force, 12 s⁻¹ torque), its collision threshold (0.6 N on
    the 0.55 kg vehicle, scaled with the weight) and its impedance reflex (d_v = 0.5 N·s/m)."""
    settings: dict[str, Any] = _limit(force_limit)
    if reaction == "impedance":
        settings["impedance"] = fig12_impedance(vehicle.mass, FIG18_DAMPING)
    return _collide(vehicle, "block", POLYSTYRENE, duration, reaction, speed, wall_x,
                    settings=settings,
                    common=_common(vehicle, FIG18_FORCE_GAIN, FIG18_TORQUE_GAIN,
                                   fc_fraction=FIG18_THRESHOLD))


MATERIALS = {"polycarbonate": POLYCARBONATE, "polystyrene": POLYSTYRENE}
"""Surface materials by name, for ``wrenchid simulate collision --material``."""


def _vec(event: dict[str, Any], where: str, *keys: str, size: int = 3,
         limit: float = 1e5) -> FloatArray:
    """A vector of ``size`` finite numbers of at most ``limit`` in magnitude, from nested keys of
    a run.json event, or a ConfigError."""
    node: Any = event
    for k in keys:
        node = node.get(k) if isinstance(node, dict) else None
    label = ".".join(keys)
    if not isinstance(node, list) or len(node) != size or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            for x in node):
        raise ConfigError(f"{where}: {label}: expected {size} finite numbers, got "
                          f"{'nothing' if node is None else repr(node)}")
    if max(abs(float(x)) for x in node) > limit:
        raise ConfigError(f"{where}: {label}: expected numbers of at most {limit:g} in "
                          f"magnitude, got {node!r}")
    return np.asarray(node, dtype=float)


def _unit(x: FloatArray, where: str, label: str) -> FloatArray:
    """``x`` normalised; from a run.json it must be a unit vector already, up to a factor of
    two (a length outside 0.5-2 is not one that was normalised and rounded)."""
    norm = float(np.linalg.norm(x))
    if not 0.5 <= norm <= 2.0:
        raise ConfigError(f"{where}: {label}: expected a unit vector, got length {norm:.3g}")
    return x / norm


def _check_reaction(reaction: str) -> None:
    if reaction not in REACTIONS:
        raise ConfigError(f"`reaction`: expected one of {', '.join(REACTIONS)}, got "
                          f"{reaction!r}", param="reaction")


def collision(vehicle: Vehicle, duration: float | None = None, reaction: str = "none",
              event: dict[str, Any] | None = None, material: str = "polycarbonate",
              normal: tuple[float, float, float] | None = None, where: str = "event",
              force_limit: float | None = None, **_: Any) -> Scenario:
    """Re-fly a collision that ``wrenchid replay`` found in a log, with another reaction.

    The vehicle approaches along the logged approach velocity (``event["onset"]``: position,
    velocity, attitude at the onset) at the logged speed and heading, and meets a plane of
    ``material`` where the isolation put the obstacle (``event["isolation"]``: plane point and
    normal, world NED; ``normal`` replaces the isolated normal, e.g. with a wall known to be
    vertical); the reference continues 1 m beyond, as in Fig. 12. A floor lies at z = 0 when
    the onset was at least 0.3 m above it, else 1 m below the onset.

    Raises:
        ConfigError: an event without an onset state or an isolated plane, one the vehicle
            was not flying into, or an onset that is not at the plane.
    """
    _check_reaction(reaction)
    if material not in MATERIALS:
        raise ConfigError(f"`material`: expected one of {', '.join(MATERIALS)}, got "
                          f"{material!r}", param="material")
    if event is None:
        raise ConfigError("`event`: expected a replayed collision event to re-fly, got none",
                          param="event")
    r_k = _vec(event, where, "onset", "position")
    v = _vec(event, where, "onset", "velocity", limit=100.0)
    q = _unit(_vec(event, where, "onset", "attitude", size=4, limit=2.0), where, "onset.attitude")
    point = _vec(event, where, "isolation", "plane_point")
    if normal is None:
        n = _unit(_vec(event, where, "isolation", "normal", limit=2.0), where, "isolation.normal")
    else:  # the user's own normal: any non-zero length
        given = np.asarray(normal, dtype=float)
        length = float(np.linalg.norm(given))
        if not (math.isfinite(length) and length > 1e-9):
            raise ConfigError(f"`normal`: expected a non-zero vector, got {list(normal)}",
                              param="normal")
        n = given / length
    speed = _check_onset(vehicle, where, r_k, v, point, n)
    d = v / speed
    rot = quat_to_matrix(q / np.linalg.norm(q))
    yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
    z_floor = 0.0 if r_k[2] < -0.3 else float(r_k[2]) + 1.0
    traj, start, t_wall = _approach(r_k, d, speed, yaw,
                                    _approach_length(vehicle, where, r_k, d, z_floor))
    limit = _limit(force_limit)
    return Scenario(
        name="collision",
        description=f"{where} re-flown at {speed:.2f} m/s into a {material} plane, "
                    f"reaction {reaction}",
        vehicle=vehicle, duration=duration or t_wall + 7.0,
        planes=(Plane.floor(z_floor), Plane.make(point, n, MATERIALS[material], "obstacle")),
        position=start, yaw=yaw, reference=traj, controller=_reflex(reaction, **limit),
        metadata={"reaction": reaction, "speed": speed, "material": material,
                  "source_event": where, "onset_position": r_k.tolist(),
                  "approach_velocity": v.tolist(), "plane_point": point.tolist(),
                  "plane_normal": n.tolist(), "floor_z": z_floor,
                  "reference_contact_time": t_wall,
                  "force_limit": _limit_value(limit["force_limit"])},
        **_common(vehicle),
    )


def _check_onset(vehicle: Vehicle, where: str, r_k: FloatArray, v: FloatArray,
                 point: FloatArray, n: FloatArray) -> float:
    """The approach speed (m/s) of an onset at ``r_k`` with velocity ``v`` into the plane
    (``point``, ``n``), after checking that it is a flight into that plane."""
    # the onset is the first touch: the body origin is within the hull's reach of the plane
    reach = float(np.max(np.linalg.norm(contact_points(vehicle), axis=1)))
    gap = float(n @ (r_k - point))
    if not -0.02 <= gap <= reach + 0.3:
        side = "inside the obstacle" if gap < 0 else "away from it"
        raise ConfigError(
            f"{where}: the onset position is {abs(gap):.3f} m {side}, measured along the "
            f"isolated plane's normal; expected the vehicle at the plane, its hull reaching "
            f"{reach:.3f} m from the body origin")
    speed = float(np.linalg.norm(v))
    into = -float(v @ n)
    if into < 0.05:
        raise ConfigError(
            f"{where}: the vehicle was not flying into the isolated plane (approach speed along "
            f"its normal {into:.3f} m/s, at least 0.05 expected): a push or a contact at rest "
            "cannot be re-flown")
    if speed > 5.0:
        raise ConfigError(f"{where}: expected an approach speed of at most 5 m/s, got "
                          f"{speed:.2f} m/s")
    return speed


def _approach_length(vehicle: Vehicle, where: str, r_k: FloatArray, d: FloatArray,
                     z_floor: float) -> float:
    """How far back along the approach direction ``d`` the re-flight starts (m): 4 m (1 m to
    accelerate, 3 m to settle on the speed), less where that would start under the floor."""
    length = 4.0
    clearance = _half_height(vehicle) + 0.15
    if d[2] < -1e-9:  # climbing into the obstacle: going back descends
        length = min(length, (z_floor - clearance - float(r_k[2])) / -float(d[2]))
    if length < 1.5:
        raise ConfigError(f"{where}: the approach climbs too steeply to re-fly above the floor "
                          f"({length:.2f} m of approach, at least 1.5 m needed)")
    return length


def _approach(r_k: FloatArray, d: FloatArray, speed: float, yaw: float = 0.0,
              length: float = 4.0) -> tuple[Trajectory, tuple[float, float, float], float]:
    """The reference of a flight into an obstacle: from ``length`` m back along the unit
    direction ``d`` it accelerates over 1 m to ``speed`` and cruises (the Table III cascade
    needs a few seconds to settle on the speed) through ``r_k``, the body origin at the first
    touch, then continues 1 m beyond and stops, as in Fig. 12.

    Returns:
        The trajectory, its start (m, NED) and the time it passes ``r_k`` (s).
    """
    def at(x: FloatArray) -> tuple[float, float, float]:
        return float(x[0]), float(x[1]), float(x[2])

    start = r_k - d * length
    t_cruise = 1.0 + 2.0 / speed
    t_wall = t_cruise + (length - 1.0) / speed
    vel = at(d * speed)
    traj = Trajectory.of([
        Waypoint(1.0, at(start), yaw=yaw),
        Waypoint(t_cruise, at(start + d), vel, yaw),
        Waypoint(t_wall + 1.0 / speed, at(r_k + d), vel, yaw),
        Waypoint(t_wall + 1.0 / speed + 1.0, at(r_k + d * (1.0 + speed / 2.0)), yaw=yaw),
    ])
    return traj, at(start), t_wall


def _collide(vehicle: Vehicle, name: str, material: ContactMaterial, duration: float | None,
             reaction: str, speed: float, wall_x: float, settings: dict[str, Any] | None = None,
             common: dict[str, Any] | None = None) -> Scenario:
    """Fly at ``speed`` into a plane of ``material`` at x = ``wall_x`` and react."""
    _check_reaction(reaction)
    if not 0.05 <= speed <= 5.0:
        raise ConfigError(f"`speed`: expected an impact speed from 0.05 to 5 m/s, got {speed}",
                          param="speed")
    contact_x = wall_x - _front(vehicle)  # body-origin x at first touch
    traj, start, t_wall = _approach(np.array([contact_x, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]),
                                    speed)
    surface = "a polycarbonate wall" if name == "wall" else "a polystyrene block"
    return Scenario(
        name=name, description=f"{speed:g} m/s into {surface} at x = {wall_x:g} m, "
        f"reaction {reaction}", vehicle=vehicle, duration=duration or t_wall + 7.0,
        planes=(Plane.floor(), Plane.wall_x(wall_x, material)),
        position=start, reference=traj, controller=_reflex(reaction, **(settings or {})),
        metadata={"reaction": reaction, "speed": speed, "wall_x": wall_x,
                  "reference_contact_time": t_wall,
                  "force_limit": _limit_value((settings or {}).get("force_limit"))},
        **(common if common is not None else _common(vehicle)),
    )


def multi_collision(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Fig. 20: take-off, three wall hits with bounce reflexes, two pushes in hover, landing."""
    z0 = _landed_z(vehicle)
    front = _front(vehicle)
    wall_x = 1.5
    hit = wall_x - front + 0.15  # reference 15 cm beyond first touch
    fly = -1.0
    ground = z0 + 0.05  # held down on the floor, as in takeoff-landing
    wps = [
        Waypoint(1.5, (0.0, 0.0, ground)),
        Waypoint(3.5, (0.0, 0.0, fly)),
        Waypoint(6.0, (hit, 0.0, fly)),
        Waypoint(8.5, (0.2, 0.4, fly)),
        Waypoint(11.0, (hit, 0.5, fly)),
        Waypoint(13.5, (0.2, -0.4, fly)),
        Waypoint(16.0, (hit, -0.5, fly)),
        Waypoint(18.5, (0.0, 0.0, fly)),
        Waypoint(26.0, (0.0, 0.0, fly)),
        Waypoint(28.5, (0.0, 0.0, ground)),
    ]
    side = float(np.max(vehicle.hull.vertices[:, 1])) if vehicle.hull is not None else 0.2
    pushes = (
        AppliedForce.push((0.0, -2.5, 0.0), (0.05, side, 0.0), 21.0, 0.25),
        AppliedForce.push((2.5, 0.0, 0.0), (-front, 0.05, 0.0), 23.5, 0.25),
    )
    ctrl = _armed(_reflex("bounce", resume=True, settle_time=0.8, timeout=4.0), 1.0, 29.5,
                  reflex_window=(4.5, 26.0))
    return Scenario(
        name="multi-collision",
        description="take-off, three wall hits with bounce reflexes, two pushes, landing",
        vehicle=vehicle, duration=duration or 31.0,
        planes=(Plane.floor(), Plane.wall_x(wall_x, POLYCARBONATE)), applied=pushes,
        position=(0.0, 0.0, z0), rotor_speed=np.zeros(vehicle.n_rotors),
        reference=Trajectory.of(wps), controller=ctrl,
        metadata={"reaction": "bounce", "wall_x": wall_x, "t_arm": 1.0, "t_disarm": 29.5,
                  "reflex_window": [4.5, 26.0], "push_times": [21.0, 23.5]},
        **_common(vehicle),
    )


def load(vehicle: Vehicle, duration: float | None = None, load_mass: float = 0.1,
         virtual_mass: float = 0.25, **_: Any) -> Scenario:
    """Fig. 17: hang ``load_mass`` under the hovering vehicle at t = 2 s, impedance control."""
    if virtual_mass <= 0:
        raise ConfigError(f"`virtual_mass`: expected a positive mass (kg), got {virtual_mass}",
                          param="virtual_mass")

    def ctrl(v: Vehicle, dt: float) -> Controller:
        return CascadedController(v, Impedance.from_tracking(virtual_mass))

    return Scenario(
        name="load", description=f"{load_mass * 1000:g} g load attached in hover, impedance "
        f"control with M_v = {virtual_mass:g} kg", vehicle=vehicle, duration=duration or 10.0,
        planes=(Plane.floor(),), applied=(AppliedForce.load(load_mass, 2.0),),
        position=(0.0, 0.0, -1.0), reference=Trajectory.hold((0.0, 0.0, -1.0)),
        controller=ctrl, metadata={"load_mass": load_mass, "virtual_mass": virtual_mass},
        **_common(vehicle),
    )


def wind_wall(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Turbulent wind and a gust in hover, then a 0.8 m/s wall hit with a stop reflex."""
    front = _front(vehicle)
    wall_x = 1.0
    contact_x = wall_x - front
    x0 = contact_x - 1.5
    speed = 0.8
    t_go = 9.0
    traj = Trajectory.of([
        Waypoint(1.0, (x0, 0.0, -1.0)),
        Waypoint(t_go, (x0, 0.0, -1.0)),
        Waypoint(t_go + 2.0, (x0 + 0.9, 0.0, -1.0), (speed, 0.0, 0.0)),
        Waypoint(t_go + 3.5, (x0 + 2.1, 0.0, -1.0), (speed, 0.0, 0.0)),
        Waypoint(t_go + 4.5, (x0 + 2.4, 0.0, -1.0)),
    ])
    # the drag of the wind (D v_w, up to about 1 N on the Hummingbird) exceeds the CD0 threshold
    # but changes slowly: only the high-pass detector (40) tells it from the impact
    wind = WindModel.make(mean=(0.0, 3.0, 0.0), turbulence=(1.0, 1.0, 0.3),
                          correlation_time=(1.5, 1.5, 0.8),
                          gusts=(Gust(4.0, 2.5, np.array([2.0, 5.0, 0.0])),))
    return Scenario(
        name="wind-wall", description="turbulent wind with a gust, then a 0.8 m/s wall hit "
        "(bounce reflex)", vehicle=vehicle, duration=duration or 18.0,
        planes=(Plane.floor(), Plane.wall_x(wall_x, POLYCARBONATE)), wind=wind,
        position=(x0, 0.0, -1.0), reference=traj, controller=_reflex("bounce"),
        metadata={"reaction": "bounce", "wall_x": wall_x, "speed": speed},
        **_common(vehicle),
    )


def takeoff_landing(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Arm on the ground, take off to 1 m, hover, land, disarm."""
    z0 = _landed_z(vehicle)
    # on the ground the reference lies 5 cm below the resting height, so the vehicle is held
    # down (thrust a little below its weight) until the take-off reference rises above it
    ground = z0 + 0.05
    traj = Trajectory.of([
        Waypoint(2.0, (0.0, 0.0, ground)),
        Waypoint(4.5, (0.0, 0.0, -1.0)),
        Waypoint(7.5, (0.0, 0.0, -1.0)),
        Waypoint(10.5, (0.0, 0.0, ground)),
    ])
    return Scenario(
        name="takeoff-landing", description="take-off to 1 m, hover, landing",
        vehicle=vehicle, duration=duration or 14.0, planes=(Plane.floor(),),
        position=(0.0, 0.0, z0), rotor_speed=np.zeros(vehicle.n_rotors), reference=traj,
        controller=_armed(_cascade, 1.0, 12.5),
        metadata={"t_arm": 1.0, "t_disarm": 12.5, "t_takeoff_ref": 2.0, "t_landing_ref": 10.5},
        **_common(vehicle),
    )


def _stand_commands(vehicle: Vehicle, duration: float) -> Callable[[FloatArray], FloatArray]:
    """Steps up, slow ramps down, per-rotor patterns; motors off at both ends (taring)."""
    n = vehicle.n_rotors
    lo = np.array([vehicle.propulsion[r.group].speed_min or 0.0 for r in vehicle.rotors])
    hi = np.array([vehicle.propulsion[r.group].speed_max or 1000.0 for r in vehicle.rotors])
    span_lo = np.maximum(lo, 0.3 * hi) + 20.0
    span_hi = 0.85 * hi
    t_on, t_off = 2.0, duration - 2.0
    # a deterministic per-rotor level sequence (golden-ratio phases give distinct patterns)
    phi = (np.sqrt(5.0) - 1.0) / 2.0
    seg = 1.0

    def levels(k: FloatArray) -> FloatArray:
        frac = (k[:, None] * phi + np.arange(n)[None, :] * 0.37) % 1.0
        out: FloatArray = span_lo + frac * (span_hi - span_lo)
        return out

    def commands(t: FloatArray) -> FloatArray:
        out = np.zeros((t.size, n))
        active = (t >= t_on) & (t < t_off)
        ta = t[active] - t_on
        k = np.floor(ta / seg)
        frac = ta / seg - k
        cur = levels(k)
        nxt = levels(k + 1.0)
        # each 1 s segment: hold the level for 0.6 s; if the next level is lower, ramp down to it
        # over the last 0.4 s (slowly, so braking stays within what the motors can do); if it is
        # higher, step up at the segment end
        ramp = np.clip((frac - 0.6) / 0.4, 0.0, 1.0)[:, None]
        down = nxt < cur
        out[active] = np.where(down, cur + ramp * (nxt - cur), cur)
        # spin-up ramp over the first 0.5 s, and a final 1.5 s ramp down to standstill
        up = np.clip(ta / 0.5, 0.0, 1.0)[:, None]
        out[active] *= up
        fall = np.clip((t_off - t[active]) / 1.5, 0.0, 1.0)[:, None]
        out[active] *= fall
        out[out < lo[None, :] * 0.5] = 0.0
        return out

    return commands


def ft_stand(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Table IV: the vehicle bolted to a six-axis F/T sensor, motors swept open-loop."""
    if vehicle.ft_sensor is None:
        where = f"{vehicle.source}: " if vehicle.source else ""
        raise ConfigError(f"{where}ft_sensor: the ft-stand scenario needs the sensor pose, "
                          "got none")
    truth = vehicle
    dur = duration or 24.0
    sensors = SensorSuite()
    sensors = replace(sensors, ft=replace(sensors.ft, enabled=True))
    return Scenario(
        name="ft-stand", description="vehicle on a six-axis F/T sensor, motor steps and ramps",
        vehicle=truth, duration=dur, rate_hz=500.0, fixed=True, position=(0.0, 0.0, 0.0),
        rotor_speed=np.zeros(vehicle.n_rotors), commands=_stand_commands(truth, dur),
        sensors=sensors, estimator=_estimator(10.0, 10.0),
    )


def excitation(vehicle: Vehicle, duration: float | None = None, **_: Any) -> Scenario:
    """Free flight following multi-sines in x, y, z and yaw (inertia and CoG identification)."""
    dur = duration or 20.0

    t = np.arange(0.0, dur + 0.5, 0.5)
    ramp = np.clip((t - 1.0) / 2.0, 0.0, 1.0)
    # peak accelerations of 2-3 m/s² (tilts up to about 20°) and 2 rad/s² in yaw
    x = ramp * (0.2 * np.sin(2 * math.pi * 0.4 * t) + 0.04 * np.sin(2 * math.pi * 1.3 * t))
    y = ramp * (0.18 * np.sin(2 * math.pi * 0.55 * t + 1.0)
                + 0.04 * np.sin(2 * math.pi * 1.7 * t + 0.5))
    z = -1.5 + 0.15 * ramp * np.sin(2 * math.pi * 0.3 * t + 2.0)
    yaw = 0.8 * ramp * np.sin(2 * math.pi * 0.25 * t)
    vx = np.gradient(x, t)
    vy = np.gradient(y, t)
    vz = np.gradient(z, t)
    wps = [Waypoint(float(t[i]), (float(x[i]), float(y[i]), float(z[i])),
                    (float(vx[i]), float(vy[i]), float(vz[i])), float(yaw[i]))
           for i in range(t.size)]
    return Scenario(
        name="excitation", description="multi-sine excitation flight (x, y, z, yaw)",
        vehicle=vehicle, duration=dur, rate_hz=500.0, planes=(Plane.floor(),),
        position=(0.0, 0.0, -1.5), reference=Trajectory.of(wps), controller=_cascade,
        **_common(vehicle),
    )


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "hover": hover,
    "wall": wall,
    "block": block,
    "collision": collision,
    "multi-collision": multi_collision,
    "load": load,
    "wind-wall": wind_wall,
    "takeoff-landing": takeoff_landing,
    "ft-stand": ft_stand,
    "excitation": excitation,
    "bounce": bounce,
    "payload": payload,
    "fast": fast,
}
"""Scenario name -> builder ``(vehicle, duration=None, **options) -> Scenario``."""


MAX_DURATION = 86400.0
"""Longest simulation :func:`build` accepts (s)."""


def build(name: str, vehicle: Vehicle | None = None, duration: float | None = None, *,
          rotor_efficiency: Sequence[float] | None = None, log: str = "speeds",
          **options: Any) -> Scenario:
    """The scenario ``name`` with the given (or default) vehicle.

    The vehicle goes through :func:`stand_vehicle` first: propulsion groups whose motor model
    (8) cannot produce the rotor torque at ``speed_max`` fly with K_q1's sign flipped; the
    scenario's ``metadata["k_q1_sign_flipped"]`` lists them (the Table IV hexacopter's
    ``upper`` and ``lower``).

    Args:
        rotor_efficiency: (N,) thrust factors η_i of the true rotors
            (:func:`wrenchid.sim.faults.with_rotor_efficiency`); the controller and estimator
            keep the vehicle file's. ``metadata["rotor_efficiency"]`` records them.
        log: ``speeds`` or ``commands`` (:data:`wrenchid.sim.faults.LOG_KINDS`).

    Raises:
        ConfigError: an unknown scenario name or an option out of range.
    """
    if log not in LOG_KINDS:
        raise ConfigError(f"`log`: expected one of {', '.join(LOG_KINDS)}, got {log!r}",
                          param="log")
    if name not in SCENARIOS:
        raise ConfigError(f"scenario: expected one of {', '.join(SCENARIOS)}, got {name!r}")
    if duration is not None and not 0 < duration <= MAX_DURATION:
        raise ConfigError(f"`duration`: expected a time above 0 and at most {MAX_DURATION:g} s "
                          f"(a day), got {duration}", param="duration")
    for key, value in options.items():
        if isinstance(value, float | int) and not isinstance(value, bool) \
                and not math.isfinite(value):
            raise ConfigError(f"`{key}`: expected a finite number, got {value}", param=key)
    v = vehicle if vehicle is not None else default_vehicle(name)
    # every scenario flies motors whose model (8) reaches the torque the propellers need
    usable = stand_vehicle(v)
    flipped = [g for g in v.propulsion if usable.propulsion[g].k_q1 != v.propulsion[g].k_q1]
    sc = SCENARIOS[name](usable, duration=duration, **options)
    sc.metadata["k_q1_sign_flipped"] = flipped
    if log == "commands":
        nominal_thrust_max(sc.nominal or sc.vehicle)    # the commands' full scale is known
        sc = replace(sc, log=log, metadata={**sc.metadata, "log": log})
    if rotor_efficiency is not None:
        truth = with_rotor_efficiency(sc.vehicle, rotor_efficiency)
        sc = replace(sc, vehicle=truth, nominal=sc.nominal or sc.vehicle,
                     metadata={**sc.metadata,
                               "rotor_efficiency": [float(e) for e in rotor_efficiency]})
    return sc
