"""Collision isolation, section VI-B of the paper: eq. (42), Fig. 10-11, Table V.

A single contact force f_e acting at r_c on the hull produces the torque m_e = r_c × f_e. The
torque fixes r_c only up to the line of action (42)

    r_c = (f̂_e × m̂_e) / (f̂_eᵀ f̂_e) + α f̂_e,

so the contact point is found by intersecting that line with the vehicle's convex hull
(``Vehicle.hull``: a box or vertices, facets from :mod:`scipy.spatial`). The force pushes into
the robot, so the contact is where the line *enters* the hull: the intersection with the smaller
α, α < 0 when the line passes through the inside near the body origin (an erratum of the printed
text: README, "What we found in the paper's text"). The contact plane in the world frame has the
normal n_p = R f̂_e/‖f̂_e‖ (out of the surface, toward the vehicle) and passes through r_p = r +
R r_c. The estimate is a low-pass of the body-frame force, so an impact appears in it in the
body axes of the impact time, while the filtered signal peaks tens of milliseconds later when
the vehicle has already rotated and rebounded:
collisions are therefore placed with the pose at detection, slow contacts with the pose of each
sample.

For collisions the high-pass-filtered wrench is used (the paper: it separates the collision from
wind forces), restarted at rest at each collision's onset on the wrench's change since then:
each collision of a sequence (a vehicle bouncing off a wall and hitting it again) is isolated on
its own window, free of the high-pass rebound of the earlier ones. For slow contacts, which the
high-pass removes, the wrench itself. A load (a payload's weight, a tether) pulls instead of
pushing: its force is the wrench over its level before the step, once the step has settled, and
its attachment point is where the line of action *leaves* the hull in the direction of the force
(there is no contact plane); its world force says which way it pulls. Before any of these,
force and torque are brought to the same estimator dynamics: with K_I,f ≠ K_I,m the estimate is
f̂ = LP_f(f_e) and m̂ = LP_m(m_e), so r_c × f̂ ≠ m̂ during a transient; filtering the force with
LP_m and the torque with LP_f gives both LP_f LP_m, for which m = r_c × f holds again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import ConfigError, DataError
from wrenchid.estimate import first_order_lowpass
from wrenchid.frames import quat_rotate

if TYPE_CHECKING:
    from wrenchid.detect import Detection, Event
    from wrenchid.estimate import WrenchEstimate
    from wrenchid.vehicle import Hull, Vehicle

__all__ = [
    "Contact",
    "Isolation",
    "IsolationConfig",
    "contact_wrench",
    "hull_entry",
    "isolate",
    "line_of_action",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def line_of_action(force: ArrayLike, torque: ArrayLike) -> FloatArray:
    """The point of the line of action (42) closest to the body origin, (f × m)/(fᵀf).

    Args:
        force: (..., 3) force (N).
        torque: (..., 3) torque about the body origin (N·m).

    Returns:
        (..., 3) point (m); NaN where the force is zero.
    """
    f = np.asarray(force, dtype=float)
    m = np.asarray(torque, dtype=float)
    ff = np.einsum("...i,...i->...", f, f)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = np.cross(f, m) / ff[..., None]
    return out


def hull_entry(
    hull: Hull, origin: ArrayLike, direction: ArrayLike, tol: float = 1e-9
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Where the lines ``origin + α direction`` enter a convex hull.

    Args:
        hull: facets ``n·x + d <= 0`` inside.
        origin: (..., 3) a point of each line (m).
        direction: (..., 3) the line directions (the force, N: α is then in m/N as in (42)).
        tol: slack (m) on the facet inequalities.

    Returns:
        ``(alpha (...,), point (..., 3), hit (...,))``: the entry parameter (the smallest α on
        the hull), the entry point, and whether the line meets the hull at all; ``alpha`` and
        ``point`` are NaN where it does not.
    """
    r0 = np.asarray(origin, dtype=float)
    u = np.asarray(direction, dtype=float)
    normals = hull.equations[:, :3]
    offsets = hull.equations[:, 3]
    dist = r0 @ normals.T + offsets  # (..., F): > 0 outside the facet plane
    den = u @ normals.T
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -dist / den
    entering = den < 0
    leaving = den > 0
    parallel_out = (~entering & ~leaving) & (dist > tol)
    a_in = np.where(entering, ratio, -np.inf).max(axis=-1)
    a_out = np.where(leaving, ratio, np.inf).min(axis=-1)
    scale = np.linalg.norm(u, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        slack = tol / scale
    hit = (a_in <= a_out + slack) & ~parallel_out.any(axis=-1) & np.isfinite(a_in)
    alpha = np.where(hit, a_in, np.nan)
    point = r0 + alpha[..., None] * u
    return alpha, point, hit


IMPACT_TIME_CONSTANTS = 5.0
"""A collision is isolated from the samples within this many force-estimator time constants
(1/K_I,f) of its onset: 0.1 s at K_I,f = 50 s⁻¹."""
LOAD_BASE_S = 0.1
"""A load's force is measured from the estimate's median over this long before its onset (s)."""


@dataclass(frozen=True)
class IsolationConfig:
    """Settings of collision isolation.

    Attributes:
        kinds: event kinds that are isolated.
        select_ratio: samples whose force is at least this fraction of the event's peak are
            used for the event's aggregate.
        trust_ratio: an event whose peak force is below ``trust_ratio`` times its detection
            threshold is flagged ``weak``.
        min_hit_fraction: an event with fewer selected samples on the hull than this fraction
            is flagged ``miss``.
    """

    kinds: tuple[str, ...] = ("collision", "contact", "load")
    select_ratio: float = 0.5
    trust_ratio: float = 2.0
    min_hit_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.select_ratio <= 1:
            raise ConfigError(f"`isolation` select_ratio: expected a number in (0, 1], got "
                              f"{self.select_ratio!r}", param="isolation")
        if not self.trust_ratio > 0:
            raise ConfigError(f"`isolation` trust_ratio: expected a positive number, got "
                              f"{self.trust_ratio!r}", param="isolation")
        if not 0 <= self.min_hit_fraction <= 1:
            raise ConfigError(f"`isolation` min_hit_fraction: expected a number in [0, 1], got "
                              f"{self.min_hit_fraction!r}", param="isolation")


@dataclass(frozen=True, eq=False)
class Contact:
    """Where one event touched the vehicle and the plane it touched; for a load, where it is
    attached and the force it pulls with.

    Attributes:
        event_id: the event's id.
        point: (3,) contact point r_c on the hull (m, body FRD); for a load its attachment
            point, where the line of action leaves the hull in the direction of the force (a
            load pulls); NaN when not found.
        alpha: median entry parameter α of (42) (m/N), negative for a force into the hull (for
            a load, the exit parameter).
        plane_point: (3,) r_p = r + R r_c (m, world NED); NaN without position, and for a
            load (no surface).
        normal: (3,) n_p = R f/‖f‖ (world NED), out of the surface toward the vehicle; NaN for a
            load.
        normal_body: (3,) f/‖f‖ (body FRD).
        force: peak force magnitude of the wrench used (N); for a load the held force.
        n_samples: samples used for the aggregate.
        hit_fraction: fraction of those samples whose line of action meets the hull.
        spread: median distance of the per-sample points from the aggregate point (m).
        flags: ``miss`` (the line of action mostly misses the hull), ``weak`` (force too small
            to trust), ``no_hull``, ``no_position``.
        force_body: (3,) the force (N, body FRD): for a load, the median held force over the
            level before it; for a collision or contact, the mean of the samples used.
        force_world: (3,) the same in the world frame (N, NED); NaN without attitude.
    """

    event_id: int
    point: FloatArray
    alpha: float
    plane_point: FloatArray
    normal: FloatArray
    normal_body: FloatArray
    force: float
    n_samples: int
    hit_fraction: float
    spread: float
    flags: tuple[str, ...] = ()
    force_body: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    force_world: FloatArray = field(default_factory=lambda: np.full(3, np.nan))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (NaN as None)."""
        def vec(v: FloatArray) -> list[float | None]:
            return [float(x) if np.isfinite(x) else None for x in v]
        out: dict[str, Any] = {
            "event_id": self.event_id, "point": vec(self.point),
            "alpha": self.alpha if np.isfinite(self.alpha) else None,
            "plane_point": vec(self.plane_point), "normal": vec(self.normal),
            "normal_body": vec(self.normal_body), "force": self.force,
            "n_samples": self.n_samples, "hit_fraction": self.hit_fraction,
            "spread": self.spread if np.isfinite(self.spread) else None,
            "flags": list(self.flags),
        }
        # the force vectors came later: records without them stay as they were
        for key in ("force_body", "force_world"):
            v = getattr(self, key)
            if np.any(np.isfinite(v)):
                out[key] = vec(v)
        return out


@dataclass(frozen=True, eq=False)
class Isolation:
    """Contact points of the events of a flight, per event and per sample.

    Attributes:
        contacts: one record per isolated event.
        point: (n, 3) per-sample contact points (m, body FRD); NaN outside isolated events.
        alpha: (n,) per-sample α; NaN outside.
        hit: (n,) whether the sample's line of action meets the hull.
    """

    contacts: tuple[Contact, ...]
    point: FloatArray
    alpha: FloatArray
    hit: BoolArray

    def by_event(self) -> dict[int, Contact]:
        """Contacts keyed by event id."""
        return {c.event_id: c for c in self.contacts}


def contact_wrench(est: WrenchEstimate) -> tuple[FloatArray, FloatArray]:
    """Force and torque brought to the same estimator dynamics, (n, 3) each.

    Every component of f̂ and m̂ is a first-order low-pass of its true value with its own gain;
    each is filtered further with the first-order low-passes of all the *other* distinct gains,
    so that every component ends up with the same filter (the product over the distinct gains)
    and m = r_c × f holds for the filtered pair.
    """
    kf, km = est.gains.k_force, est.gains.k_torque
    distinct = sorted(set(kf.tolist()) | set(km.tolist()))
    if len(distinct) == 1:
        return np.asarray(est.force, dtype=float), np.asarray(est.torque, dtype=float)
    dt = est.dt

    def equalise(x: FloatArray, gains: FloatArray) -> FloatArray:
        out = np.array(x, dtype=float)
        for j in range(3):
            for g in distinct:
                if g != gains[j]:
                    out[:, j] = first_order_lowpass(out[:, j], g, dt)
        return out

    return equalise(est.force, kf), equalise(est.torque, km)


def _highpass(x: FloatArray, b: FloatArray, a: FloatArray) -> FloatArray:
    out = np.empty_like(x)
    for j in range(x.shape[1]):
        out[:, j] = scipy.signal.lfilter(b, a, x[:, j])
    return out


@dataclass(frozen=True, eq=False)
class _Context:
    """What every event's isolation needs."""

    f_eq: FloatArray
    m_eq: FloatArray
    b: FloatArray
    a: FloatArray
    hull: Hull | None
    q: FloatArray | None
    pos: FloatArray | None
    impact_n: int
    base_n: int
    settle_n: int
    detection: Detection
    cfg: IsolationConfig


@dataclass(frozen=True, eq=False)
class _Window:
    """The wrench an event is isolated from: samples ``idx``, force ``f``, torque ``m``."""

    idx: NDArray[np.int64]
    f: FloatArray
    m: FloatArray
    ref: FloatArray
    threshold: float
    pull: bool


def _window(ctx: _Context, ev: Event) -> _Window:
    """Collisions: the wrench's change since the onset through the high-pass restarted there
    (each collision of a sequence on its own window, free of the earlier ones' rebound), over
    the first IMPACT_TIME_CONSTANTS; contacts: the wrench itself; loads: the wrench over its
    level before the onset, once the step has settled."""
    det = ctx.detection
    s = ev.i_start
    if ev.kind == "collision":
        end = min(ev.i_end, s + ctx.impact_n)
        f = _highpass(ctx.f_eq[s:end + 1] - ctx.f_eq[s], ctx.b, ctx.a)
        m = _highpass(ctx.m_eq[s:end + 1] - ctx.m_eq[s], ctx.b, ctx.a)
        rise = ctx.f_eq[s:end + 1] - ctx.f_eq[s]
        idx = np.arange(s, end + 1)
        return _Window(idx, f, m, _largest(rise), float(np.max(det.f_c)), False)
    if ev.kind == "load":
        lo = max(0, s - ctx.base_n)
        base_f = np.median(ctx.f_eq[lo:s], axis=0) if s > lo else ctx.f_eq[s]
        base_m = np.median(ctx.m_eq[lo:s], axis=0) if s > lo else ctx.m_eq[s]
        first = min(s + ctx.settle_n, ev.i_end)
        idx = np.arange(first, ev.i_end + 1)
        f = ctx.f_eq[first:ev.i_end + 1] - base_f
        m = ctx.m_eq[first:ev.i_end + 1] - base_m
        return _Window(idx, f, m, np.median(f, axis=0), float(det.f_k), True)
    idx = np.arange(s, ev.i_end + 1)
    f, m = ctx.f_eq[s:ev.i_end + 1], ctx.m_eq[s:ev.i_end + 1]
    return _Window(idx, f, m, _largest(ctx.f_eq[s:ev.i_end + 1] - ctx.f_eq[s]),
                   float(det.f_k), False)


def _largest(rise: FloatArray) -> FloatArray:
    """The contact force's direction: the largest rise of the (low-pass) estimate over its
    value at the onset. The high-pass answers a pulse with a lobe the other way afterwards (the
    larger one for slow pushes), and wind may have triggered the event's first sample."""
    out: FloatArray = rise[int(np.argmax(np.einsum("ij,ij->i", rise, rise)))]
    return out


def _event_contact(ctx: _Context, ev: Event, n: int
                   ) -> tuple[Contact, NDArray[np.int64], FloatArray, FloatArray, BoolArray]:
    """One event's contact record and its per-sample indices, points, α and hits."""
    win = _window(ctx, ev)
    cfg = ctx.cfg
    f, m = win.f, win.m
    strength = np.linalg.norm(f, axis=1)
    aligned = (f @ win.ref > 0) & (strength > 0)
    peak = float(strength[aligned].max()) if aligned.any() else 0.0
    if win.pull:
        peak = float(np.linalg.norm(win.ref))
    flags: list[str] = []
    if peak < cfg.trust_ratio * win.threshold:
        flags.append("weak")
    sel = aligned & (strength >= cfg.select_ratio * peak)
    if not sel.any():
        sel = strength >= strength.max()
    r0 = line_of_action(f[sel], m[sel])
    nb_sum = f[sel].sum(axis=0)
    nb = nb_sum / max(float(np.linalg.norm(nb_sum)), 1e-300)
    idx = win.idx[sel]
    if ctx.hull is None:
        flags.append("no_hull")
        pts, al = np.full((idx.size, 3), np.nan), np.full(idx.size, np.nan)
        hits = np.zeros(idx.size, dtype=bool)
    else:
        # a contact pushes: where the line enters the hull; a load pulls: where it leaves
        al, pts, hits = hull_entry(ctx.hull, r0, -f[sel] if win.pull else f[sel])
    hit_fraction = float(hits.mean()) if idx.size else 0.0
    if ctx.hull is not None and hit_fraction < cfg.min_hit_fraction:
        flags.append("miss")
    if hits.any():
        p_agg = np.median(pts[hits], axis=0)
        a_agg = float(np.median(al[hits]))
        spread = float(np.median(np.linalg.norm(pts[hits] - p_agg, axis=1)))
    else:
        p_agg, a_agg, spread = np.full(3, np.nan), float("nan"), float("nan")
    force_body = np.median(f[sel], axis=0) if win.pull else f[sel].mean(axis=0)
    normal, plane_point, force_world = _in_world(ctx, ev, idx, f[sel], pts, hits, win.pull,
                                                 flags, n)
    contact = Contact(ev.id, p_agg, a_agg, plane_point, normal, nb, peak, int(idx.size),
                      hit_fraction, spread, tuple(flags), force_body, force_world)
    return contact, idx, pts, al, hits


def _in_world(ctx: _Context, ev: Event, idx: NDArray[np.int64], f: FloatArray, pts: FloatArray,
              hits: BoolArray, pull: bool, flags: list[str], n: int
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normal, plane point and world force of an event.

    The pose the force acted in: for an impact, the pose at detection (the filtered force peaks
    tens of ms later, while the vehicle already rotates and rebounds); for a slow contact or a
    load, the pose of each sample."""
    nan3 = np.full(3, np.nan)
    if ev.kind == "collision":
        pose_idx = np.full(idx.size, min(max(ev.i_detect, 0), n - 1))
    else:
        pose_idx = idx
    normal = force_world = nan3
    if ctx.q is not None and idx.size:
        world_f = quat_rotate(ctx.q[pose_idx], f)
        nw_sum = world_f.sum(axis=0)
        force_world = np.median(world_f, axis=0) if pull else world_f.mean(axis=0)
        if not pull:
            normal = nw_sum / max(float(np.linalg.norm(nw_sum)), 1e-300)
    plane_point = nan3
    if pull:
        return normal, plane_point, force_world
    if ctx.pos is not None and ctx.q is not None and hits.any():
        rp = ctx.pos[pose_idx][hits] + quat_rotate(ctx.q[pose_idx][hits], pts[hits])
        plane_point = np.median(rp, axis=0)
    elif ctx.pos is None:
        flags.append("no_position")
    return normal, plane_point, force_world


def isolate(
    detection: Detection,
    est: WrenchEstimate,
    vehicle: Vehicle,
    *,
    attitude: ArrayLike | None = None,
    position: ArrayLike | None = None,
    config: IsolationConfig | None = None,
) -> Isolation:
    """Contact point and plane of each collision and contact event, attachment point and force
    of each load.

    Args:
        detection: events and the detector settings (the high-pass H).
        est: the wrench estimate the detection was made from.
        vehicle: the hull (``vehicle.hull``); without one, points are NaN and flagged.
        attitude: (n, 4) quaternions (w, x, y, z), body to world NED: for the world normal.
        position: (n, 3) body-origin position (m, world NED): for the plane position.
        config: isolation settings.

    Returns:
        Per-event contacts and per-sample values.
    """
    cfg = config if config is not None else IsolationConfig()
    n = len(est)
    q = None if attitude is None else np.asarray(attitude, dtype=float)
    pos = None if position is None else np.asarray(position, dtype=float)
    for name, arr, width in (("attitude", q, 4), ("position", pos, 3)):
        if arr is not None and arr.shape != (n, width):
            raise DataError(f"isolate: `{name}`: expected shape ({n}, {width}), got "
                            f"{arr.shape}", param=name)
    point = np.full((n, 3), np.nan)
    alpha = np.full(n, np.nan)
    hit = np.zeros(n, dtype=bool)
    targets = [e for e in detection.events if e.kind in cfg.kinds]
    if not targets:
        return Isolation((), point, alpha, hit)
    f_eq, m_eq = contact_wrench(est)
    b, a = detection.config.highpass_coefficients(est.dt)
    k_min = float(np.min(est.gains.k_force))
    # an impact's force is estimated within a few estimator time constants of its onset; a
    # collision event can last much longer (a vehicle pressed against the obstacle after it),
    # and what follows the impact is not the impact's direction or line of action
    impact_n = max(1, round(IMPACT_TIME_CONSTANTS / k_min / est.dt))
    ctx = _Context(f_eq, m_eq, b, a, vehicle.hull, q, pos, impact_n,
                   max(1, round(LOAD_BASE_S / est.dt)), impact_n, detection, cfg)
    contacts: list[Contact] = []
    for ev in targets:
        contact, idx, pts, al, hits = _event_contact(ctx, ev, n)
        point[idx], alpha[idx], hit[idx] = pts, al, hits
        contacts.append(contact)
    return Isolation(tuple(contacts), point, alpha, hit)
