"""Rotations, quaternions and the frame conventions of wrenchid.

Conventions (README, "Conventions"): the world frame is North-East-Down (NED), the body frame is
Forward-Right-Down (FRD), gravity is ``+g e3``. A quaternion is stored as ``(w, x, y, z)``
(Hamilton, scalar first) and rotates body vectors into the world frame, ``v_w = R(q) v_b``.
ROS data follow REP-103 (world ENU, body FLU) and are converted on reading with the functions
here. All functions are vectorised: a leading dimension of samples is allowed everywhere.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ENU_TO_NED",
    "FLU_TO_FRD",
    "GRAVITY",
    "Frame",
    "QuatCarry",
    "body_flu_to_frd",
    "hemisphere_align",
    "matrix_to_quat",
    "quat_conjugate",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_euler",
    "quat_to_matrix",
    "rpy_to_matrix",
    "skew",
    "slerp",
    "slerp_aligned",
    "transform_wrench",
    "world_enu_to_ned",
    "world_quat_ros_to_ned",
]

FloatArray = NDArray[np.float64]

GRAVITY = 9.81
"""Acceleration of gravity (m/s²), the value the paper uses."""

Frame = Literal["ros", "ned"]
"""How a source's vectors are expressed: ``ros`` = ENU/FLU (REP-103), ``ned`` = NED/FRD."""

ENU_TO_NED: FloatArray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Maps a world vector in ENU to NED: ``v_ned = ENU_TO_NED @ v_enu`` (its own inverse)."""

FLU_TO_FRD: FloatArray = np.diag([1.0, -1.0, -1.0])
"""Maps a body vector in FLU to FRD: ``v_frd = FLU_TO_FRD @ v_flu`` (its own inverse)."""

_ENU_TO_NED_QUAT = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])  # rotation ENU->NED
_FLU_TO_FRD_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about x


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix S(v) with ``S(v) @ b == cross(v, b)``.

    Args:
        v: vector(s), shape (..., 3).

    Returns:
        Matrices of shape (..., 3, 3).
    """
    a = np.asarray(v, dtype=float)
    s = np.zeros((*a.shape[:-1], 3, 3))
    s[..., 0, 1] = -a[..., 2]
    s[..., 0, 2] = a[..., 1]
    s[..., 1, 0] = a[..., 2]
    s[..., 1, 2] = -a[..., 0]
    s[..., 2, 0] = -a[..., 1]
    s[..., 2, 1] = a[..., 0]
    return s


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternions with a non-negative scalar part, shape (..., 4) as (w, x, y, z)."""
    a = np.asarray(q, dtype=float)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    out = a / np.where(n > 0.0, n, 1.0)
    res: FloatArray = np.where(out[..., :1] < 0.0, -out, out)
    return res


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate (inverse for unit quaternions), shape (..., 4)."""
    a = np.array(q, dtype=float)
    a[..., 1:] *= -1.0
    return a


def quat_multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q`` (apply q first, then p), shapes broadcast over (..., 4)."""
    a = np.asarray(p, dtype=float)
    b = np.asarray(q, dtype=float)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrices R (body to world) from quaternions.

    Args:
        q: (..., 4) as (w, x, y, z); normalised here.

    Returns:
        (..., 3, 3) rotation matrices.
    """
    u = np.asarray(q, dtype=float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    w, x, y, z = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    r = np.empty((*u.shape[:-1], 3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def matrix_to_quat(r: ArrayLike) -> FloatArray:
    """Quaternions (w, x, y, z), w >= 0, from rotation matrices of shape (..., 3, 3).

    Uses the numerically robust branch on the largest diagonal combination.
    """
    m = np.asarray(r, dtype=float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    i = k == 0
    s = np.sqrt(np.maximum(1.0 + tr[i], 1e-300)) * 2
    q[i] = np.stack(
        [0.25 * s, (m[i, 2, 1] - m[i, 1, 2]) / s, (m[i, 0, 2] - m[i, 2, 0]) / s,
         (m[i, 1, 0] - m[i, 0, 1]) / s], axis=1)
    i = k == 1
    s = np.sqrt(np.maximum(1.0 + m[i, 0, 0] - m[i, 1, 1] - m[i, 2, 2], 1e-300)) * 2
    q[i] = np.stack(
        [(m[i, 2, 1] - m[i, 1, 2]) / s, 0.25 * s, (m[i, 0, 1] + m[i, 1, 0]) / s,
         (m[i, 0, 2] + m[i, 2, 0]) / s], axis=1)
    i = k == 2
    s = np.sqrt(np.maximum(1.0 + m[i, 1, 1] - m[i, 0, 0] - m[i, 2, 2], 1e-300)) * 2
    q[i] = np.stack(
        [(m[i, 0, 2] - m[i, 2, 0]) / s, (m[i, 0, 1] + m[i, 1, 0]) / s, 0.25 * s,
         (m[i, 1, 2] + m[i, 2, 1]) / s], axis=1)
    i = k == 3
    s = np.sqrt(np.maximum(1.0 + m[i, 2, 2] - m[i, 0, 0] - m[i, 1, 1], 1e-300)) * 2
    q[i] = np.stack(
        [(m[i, 1, 0] - m[i, 0, 1]) / s, (m[i, 0, 2] + m[i, 2, 0]) / s,
         (m[i, 1, 2] + m[i, 2, 1]) / s, 0.25 * s], axis=1)
    return quat_normalize(q).reshape(*shape, 4)


def quat_rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate body vectors into the world frame: ``R(q) v``; shapes (..., 4) and (..., 3).

    ``v + 2w (q_v × v) + q_v × (2 q_v × v)`` with the unit quaternion (w, q_v), written out per
    component (the same products and sums as :func:`numpy.cross`, without its temporaries).
    """
    u = np.asarray(q, dtype=float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    vec = np.asarray(v, dtype=float)
    w, x, y, z = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    v0, v1, v2 = vec[..., 0], vec[..., 1], vec[..., 2]
    t0 = 2.0 * (y * v2 - z * v1)
    t1 = 2.0 * (z * v0 - x * v2)
    t2 = 2.0 * (x * v1 - y * v0)
    out: FloatArray = np.empty((*np.broadcast_shapes(u.shape[:-1], vec.shape[:-1]), 3))
    out[..., 0] = v0 + w * t0 + (y * t2 - z * t1)
    out[..., 1] = v1 + w * t1 + (z * t0 - x * t2)
    out[..., 2] = v2 + w * t2 + (x * t1 - y * t0)
    return out


def quat_to_euler(q: ArrayLike) -> FloatArray:
    """Roll, pitch, yaw (rad), the aerospace Z-Y-X sequence, shape (..., 3)."""
    u = quat_normalize(q)
    w, x, y, z = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def rpy_to_matrix(rpy: ArrayLike) -> FloatArray:
    """Rotation matrix from roll, pitch, yaw (rad), Z-Y-X: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Args:
        rpy: (..., 3).

    Returns:
        (..., 3, 3).
    """
    a = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    r = np.empty((*a.shape[:-1], 3, 3))
    r[..., 0, 0] = cy * cp
    r[..., 0, 1] = cy * sp * sr - sy * cr
    r[..., 0, 2] = cy * sp * cr + sy * sr
    r[..., 1, 0] = sy * cp
    r[..., 1, 1] = sy * sp * sr + cy * cr
    r[..., 1, 2] = sy * sp * cr - cy * sr
    r[..., 2, 0] = -sp
    r[..., 2, 1] = cp * sr
    r[..., 2, 2] = cp * cr
    return r


def world_enu_to_ned(v: ArrayLike) -> FloatArray:
    """World vectors from ENU to NED (also NED to ENU), shape (..., 3)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def body_flu_to_frd(v: ArrayLike) -> FloatArray:
    """Body vectors from FLU to FRD (also FRD to FLU), shape (..., 3)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 0], -a[..., 1], -a[..., 2]], axis=-1)


def world_quat_ros_to_ned(q_enu_flu: ArrayLike) -> FloatArray:
    """Orientation of a FLU body in ENU to the same physical orientation of FRD in NED.

    ``R_ned_frd = ENU_TO_NED @ R_enu_flu @ FLU_TO_FRD``; the map is its own inverse.

    Args:
        q_enu_flu: (..., 4) as (w, x, y, z).

    Returns:
        (..., 4) as (w, x, y, z), w >= 0.
    """
    q = np.asarray(q_enu_flu, dtype=float)
    return quat_normalize(quat_multiply(quat_multiply(_ENU_TO_NED_QUAT, q), _FLU_TO_FRD_QUAT))


QuatCarry = tuple[FloatArray, float]
"""The last unit quaternion of a sequence (before hemisphere alignment) and its sign."""


def hemisphere_align(q_src: ArrayLike, carry: QuatCarry | None = None
                     ) -> tuple[FloatArray, QuatCarry]:
    """Unit quaternions, each negated where needed to lie in the hemisphere of the one before,
    so that interpolating neighbours takes the short arc.

    Args:
        q_src: (n, 4) quaternions (w, x, y, z), n >= 1.
        carry: what the call on the samples before returned, to continue a sequence given in
            pieces (None: ``q_src`` starts it).

    Returns:
        ``(aligned (n, 4), carry)``; the pieces of a sequence give the same aligned quaternions
        as the whole sequence at once.
    """
    qs = np.array(q_src, dtype=float)
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    if carry is None:
        prev, sign0 = qs[:1], 1.0
        cos_k = np.einsum("ij,ij->i", qs[1:], qs[:-1])
        lead = np.array([1.0])
    else:
        prev, sign0 = carry[0][None, :], float(carry[1])
        cos_k = np.einsum("ij,ij->i", qs, np.concatenate([prev, qs[:-1]]))
        lead = np.zeros(0)
    sign = np.concatenate([lead, np.where(cos_k < 0.0, -1.0, 1.0)])
    chain = np.cumprod(sign) * sign0
    out_carry: QuatCarry = (qs[-1].copy(), float(chain[-1]))
    qs *= chain[:, None]
    return qs, out_carry


_SLERP_BLOCK = 16384
"""Query times slerped at once by :func:`slerp_aligned`: its temporaries stay in the cache."""


def slerp_aligned(t: ArrayLike, t_src: ArrayLike, q_aligned: ArrayLike) -> FloatArray:
    """:func:`slerp` of quaternions already passed through :func:`hemisphere_align`.

    ``t_src`` may be a part of a longer sequence that brackets the query times ``t``: the result
    is the same as with the whole sequence. The queries are taken in blocks of
    :data:`_SLERP_BLOCK` (row-wise arithmetic: the same numbers as all at once).
    """
    tq = np.asarray(t, dtype=float)
    ts = np.asarray(t_src, dtype=float)
    qs = np.asarray(q_aligned, dtype=float)
    if ts.size == 1:
        return quat_normalize(np.repeat(qs, tq.size, axis=0))
    idx = np.clip(np.searchsorted(ts, tq, side="right") - 1, 0, ts.size - 2)
    out: FloatArray = np.empty((tq.size, 4))
    for a in range(0, tq.size, _SLERP_BLOCK):
        b = min(tq.size, a + _SLERP_BLOCK)
        _slerp_block(tq[a:b], ts, qs, idx[a:b], out[a:b])
    return out


def _slerp_block(tq: FloatArray, ts: FloatArray, qs: FloatArray, idx: NDArray[np.intp],
                 out: FloatArray) -> None:
    """Slerp of the queries ``tq`` in the source intervals ``idx`` into ``out``."""
    lo, hi = int(idx.min()), int(idx.max()) + 2
    if hi - lo <= 2 * idx.size + 2:
        # the arcs once per source interval of the block's span rather than per query
        q = qs[lo:hi]
        theta_k = np.arccos(np.minimum(np.abs(np.einsum("ij,ij->i", q[1:], q[:-1])), 1.0))
        sin_k = np.sin(theta_k)
        j = idx - lo
        theta, sin = theta_k[j], sin_k[j]
        q0, q1 = q[j], q[j + 1]
    else:  # scattered queries: the arcs of their own intervals
        q0, q1 = qs[idx], qs[idx + 1]
        theta = np.arccos(np.minimum(np.abs(np.einsum("ij,ij->i", q1, q0)), 1.0))
        sin = np.sin(theta)
    t0 = ts[idx]
    dt = ts[idx + 1] - t0
    h = np.clip((tq - t0) / np.where(dt > 0.0, dt, 1.0), 0.0, 1.0)
    small = sin < 1e-9
    inv = 1.0 / np.where(small, 1.0, sin)
    w0 = np.where(small, 1.0 - h, np.sin((1.0 - h) * theta) * inv)
    w1 = np.where(small, h, np.sin(h * theta) * inv)
    np.multiply(q0, w0[:, None], out=out)
    out += q1 * w1[:, None]
    scale = 1.0 / np.sqrt(np.einsum("ij,ij->i", out, out))
    scale[out[:, 0] < 0.0] *= -1.0
    out *= scale[:, None]


def slerp(t: ArrayLike, t_src: ArrayLike, q_src: ArrayLike) -> FloatArray:
    """Spherical linear interpolation of quaternions onto new times.

    Args:
        t: query times, shape (m,), any unit consistent with ``t_src``.
        t_src: increasing sample times, shape (n,), n >= 1.
        q_src: quaternions at ``t_src``, shape (n, 4) as (w, x, y, z).

    Returns:
        (m, 4) unit quaternions with w >= 0; queries outside ``t_src`` take the nearest end value.
    """
    aligned, _ = hemisphere_align(q_src)
    return slerp_aligned(t, t_src, aligned)


def transform_wrench(
    force: ArrayLike, torque: ArrayLike, rotation: ArrayLike, origin: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Express a wrench measured in a sensor frame in the body frame about the body origin.

    With ``R`` the sensor axes expressed in the body frame and ``p`` the sensor origin in the body
    frame: ``f_b = R f_s`` and ``m_b = R m_s + p × f_b``.

    Args:
        force: (n, 3) force in sensor axes (N).
        torque: (n, 3) torque about the sensor origin in sensor axes (N·m).
        rotation: (3, 3) rotation from sensor axes to body axes.
        origin: (3,) sensor origin in the body frame (m).

    Returns:
        ``(force_b, torque_b)``, each (n, 3).
    """
    r = np.asarray(rotation, dtype=float)
    p = np.asarray(origin, dtype=float)
    f_b = np.asarray(force, dtype=float) @ r.T
    m_b = np.asarray(torque, dtype=float) @ r.T + np.cross(p, f_b)
    return f_b, m_b
