"""Scenarios for the situations the detector must get right on real flights.

``bounce``
    the Hummingbird flies at ``speed`` (0.8 m/s) into the stock polycarbonate wall with no
    reaction, its reference 6 cm beyond the first touch: it bounces off, the position loop brings
    it back, and it hits again, three times 0.6-0.8 s apart in 7.35 s (one collision each).
``payload``
    hover at 1 m; a payload of ``load_mass`` (0.102 kg, a 1 N weight) is hung at ``attach``
    (body FRD, default under the body origin on the hull's bottom face) from 3 s to 7 s (a
    ``load`` event, not a collision); an off-centre ``attach`` shifts the centre of gravity.
``fast``
    free flight with dashes at ``speed`` (4 m/s) north and back, then at three quarters of it
    east and back, under the vehicle's drag (``drag`` of its vehicle file): nothing to detect,
    once the drag is modelled.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wrenchid.errors import ConfigError
from wrenchid.sim.contact import POLYCARBONATE, Plane
from wrenchid.sim.forces import AppliedForce
from wrenchid.sim.runner import Scenario
from wrenchid.sim.scenario_parts import cascade, common, front, half_height
from wrenchid.sim.trajectory import Trajectory, Waypoint
from wrenchid.vehicle import Vehicle

__all__ = ["BOUNCE_OVERSHOOT", "PAYLOAD_WINDOW", "bounce", "fast", "payload"]

BOUNCE_OVERSHOOT = 0.06
"""How far beyond the first touch the bounce scenario's reference lies (m)."""
PAYLOAD_WINDOW = (3.0, 7.0)
"""When the payload hangs on (s)."""


def bounce(vehicle: Vehicle, duration: float | None = None, speed: float = 0.8,
           **_: Any) -> Scenario:
    """Fly at ``speed`` into a polycarbonate wall at x = 1 m, no reaction, reference beyond it."""
    if not 0.2 <= speed <= 3.0:
        raise ConfigError(f"`speed`: expected an approach speed from 0.2 to 3 m/s, got {speed}",
                          param="speed")
    wall_x = 1.0
    touch = wall_x - front(vehicle)
    t_touch = 1.0 + 1.2 / speed
    traj = Trajectory.of([
        Waypoint(1.0, (touch - 1.2, 0.0, -1.0)),
        Waypoint(t_touch, (touch, 0.0, -1.0), (speed, 0.0, 0.0)),
        Waypoint(t_touch + 0.3, (touch + BOUNCE_OVERSHOOT, 0.0, -1.0)),
    ])
    return Scenario(
        name="bounce", description=f"{speed:g} m/s into a polycarbonate wall, no reaction, "
        "bouncing off and hitting it again", vehicle=vehicle, duration=duration or 7.35,
        planes=(Plane.floor(), Plane.wall_x(wall_x, POLYCARBONATE)),
        position=(touch - 1.2, 0.0, -1.0), reference=traj, controller=cascade,
        metadata={"reaction": "none", "speed": speed, "wall_x": wall_x,
                  "overshoot": BOUNCE_OVERSHOOT},
        **common(vehicle),
    )


def payload(vehicle: Vehicle, duration: float | None = None, load_mass: float = 0.102,
            attach: ArrayLike | None = None, **_: Any) -> Scenario:
    """Hover at 1 m; a payload of ``load_mass`` hangs at ``attach`` over PAYLOAD_WINDOW."""
    if not 0.0 < load_mass <= 2.0 * vehicle.mass:
        raise ConfigError(f"`load_mass`: expected a mass above 0 and at most twice the "
                          f"vehicle's ({2.0 * vehicle.mass:g} kg), got {load_mass}",
                          param="load_mass")
    point = (np.array([0.0, 0.0, half_height(vehicle)]) if attach is None
             else np.asarray(attach, dtype=float).reshape(3))
    if not np.all(np.isfinite(point)) or float(np.max(np.abs(point))) > 10.0:
        raise ConfigError(f"`attach`: expected a point within 10 m of the body origin (m, "
                          f"body FRD), got {point.tolist()}", param="attach")
    t_on, t_off = PAYLOAD_WINDOW
    return Scenario(
        name="payload", description=f"{load_mass * 1000:g} g payload hung at "
        f"{np.round(point, 3).tolist()} m from {t_on:g} to {t_off:g} s in hover",
        vehicle=vehicle, duration=duration or 10.0, planes=(Plane.floor(),),
        applied=(AppliedForce.load(load_mass, t_on, point, t_off),),
        position=(0.0, 0.0, -1.0), reference=Trajectory.hold((0.0, 0.0, -1.0)),
        controller=cascade,
        metadata={"load_mass": load_mass, "attach": point.tolist(), "t_on": t_on,
                  "t_off": t_off},
        **common(vehicle),
    )


def _xyz(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _dash(t0: float, start: np.ndarray, direction: np.ndarray, speed: float
          ) -> tuple[list[Waypoint], float, np.ndarray]:
    """Accelerate over 1.5 s, cruise 2 s, stop over 1.5 s, hold 1.5 s; then the way back."""
    out: list[Waypoint] = []
    pos, t = start.copy(), t0
    for sign in (1.0, -1.0):
        d = sign * direction
        v = _xyz(speed * d)
        a = pos + 0.75 * speed * d
        b = a + 2.0 * speed * d
        c = b + 0.75 * speed * d
        out += [Waypoint(t + 1.5, _xyz(a), v), Waypoint(t + 3.5, _xyz(b), v),
                Waypoint(t + 5.0, _xyz(c)), Waypoint(t + 6.5, _xyz(c))]
        pos, t = c, t + 6.5
    return out, t, pos


def fast(vehicle: Vehicle, duration: float | None = None, speed: float = 4.0,
         **_: Any) -> Scenario:
    """Dashes at ``speed`` north and back, then at 0.75 ``speed`` east and back, at 1.5 m."""
    if not 0.5 <= speed <= 10.0:
        raise ConfigError(f"`speed`: expected a dash speed from 0.5 to 10 m/s, got {speed}",
                          param="speed")
    home = np.array([0.0, 0.0, -1.5])
    wps = [Waypoint(2.0, _xyz(home))]
    north, t, pos = _dash(2.0, home, np.array([1.0, 0.0, 0.0]), speed)
    east, t, pos = _dash(t, pos, np.array([0.0, 1.0, 0.0]), 0.75 * speed)
    wps += north + east
    return Scenario(
        name="fast", description=f"free flight, dashes at {speed:g} m/s under drag",
        vehicle=vehicle, duration=duration or t + 1.0, planes=(Plane.floor(),),
        position=_xyz(home), reference=Trajectory.of(wps), controller=cascade,
        metadata={"speed": speed, "drag": None if vehicle.drag is None
                  else [float(x) for x in vehicle.drag]},
        **common(vehicle),
    )
