"""Vectorised planar geometry for the simulator (numpy, SI units, REP-103 frames).

The simulator moves hundreds of robots per step, so it needs the conventions of
``formation_cpp`` (docs/conventions.md) over arrays. These functions mirror the C++
core one for one; ``tests/python/test_sim_geometry.py`` checks them against it.
Poses are arrays ``(..., 3)`` of ``[x, y, theta]``, twists ``(..., 2)`` of ``[v, omega]``.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def wrap_pi(a):
    """Wraps angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, TWO_PI) - np.pi  # [-pi, pi)
    return np.where(w == -np.pi, np.pi, w)


def wrap_2pi(a):
    """Wraps angles to [0, 2*pi)."""
    w = np.mod(np.asarray(a, dtype=float), TWO_PI)
    return np.where(w >= TWO_PI, 0.0, w)


def sinc(h):
    """sin(h)/h with its series near 0 (no division by a small angle)."""
    h = np.asarray(h, dtype=float)
    small = np.abs(h) < 1e-3
    safe = np.where(small, 1.0, h)
    h2 = h * h
    return np.where(small, 1.0 - h2 / 6.0 + h2 * h2 / 120.0, np.sin(safe) / safe)


def predict(pose, twist, dt):
    """Exact arc of eq. (4) in chord form, continuous as omega -> 0 (eq. 5's limit).

    pose (..., 3), twist (..., 2), dt [s] scalar or broadcastable. Returns (..., 3).
    """
    pose = np.asarray(pose, dtype=float)
    twist = np.asarray(twist, dtype=float)
    v, w = twist[..., 0], twist[..., 1]
    half = 0.5 * w * dt
    chord = v * dt * sinc(half)
    mid = pose[..., 2] + half
    out = np.empty(np.broadcast_shapes(pose.shape, twist.shape[:-1] + (3,)))
    out[..., 0] = pose[..., 0] + chord * np.cos(mid)
    out[..., 1] = pose[..., 1] + chord * np.sin(mid)
    out[..., 2] = wrap_pi(pose[..., 2] + w * dt)
    return out


def relative(a, b):
    """``b`` expressed in the frame of ``a`` (both in a common frame): a^-1 * b."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    dx = b[..., 0] - a[..., 0]
    dy = b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_pi(b[..., 2] - a[..., 2])
    return out


def compose(a, b):
    """a * b: ``b`` given in the frame of ``a``, returned in a's parent frame."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    out[..., 1] = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    out[..., 2] = wrap_pi(a[..., 2] + b[..., 2])
    return out


def inverse(a):
    """The parent frame's origin expressed in the pose's frame."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(a.shape)
    out[..., 0] = -(c * a[..., 0] + s * a[..., 1])
    out[..., 1] = s * a[..., 0] - c * a[..., 1]
    out[..., 2] = wrap_pi(-a[..., 2])
    return out


def slot_from_relative(leader_in_f):
    """(l, phi) from L's pose in F's frame: phi = direction of F seen in L's frame, [0, 2pi).

    Returns (..., 2) of [l, phi].
    """
    f_in_l = inverse(leader_in_f)
    out = np.empty(f_in_l.shape[:-1] + (2,))
    out[..., 0] = np.hypot(f_in_l[..., 0], f_in_l[..., 1])
    out[..., 1] = wrap_2pi(np.arctan2(f_in_l[..., 1], f_in_l[..., 0]))
    return out


def slot_error(desired, measured):
    """Eq. (6): e_l = l_d - l, e_phi = wrap(phi_d - phi). Arrays (..., 2) -> (..., 2)."""
    desired = np.asarray(desired, dtype=float)
    measured = np.asarray(measured, dtype=float)
    out = np.empty(np.broadcast_shapes(desired.shape, measured.shape))
    out[..., 0] = desired[..., 0] - measured[..., 0]
    out[..., 1] = wrap_pi(desired[..., 1] - measured[..., 1])
    return out


def slot_position(slot):
    """Follower position (x, y) in the leader's frame for slots (..., 2)."""
    slot = np.asarray(slot, dtype=float)
    return np.stack([slot[..., 0] * np.cos(slot[..., 1]), slot[..., 0] * np.sin(slot[..., 1])], -1)


def mark_from_relative(leader_in_f):
    """What F's camera measures of L's mark: (..., 3) of [distance, bearing, azimuth].

    bearing = direction of L's centre in F's frame, (-pi, pi]; azimuth = direction of F's
    centre in L's frame, [0, 2pi) (= phi).
    """
    rel = np.asarray(leader_in_f, dtype=float)
    out = np.empty(rel.shape)
    out[..., 0] = np.hypot(rel[..., 0], rel[..., 1])
    out[..., 1] = wrap_pi(np.arctan2(rel[..., 1], rel[..., 0]))
    f_in_l = inverse(rel)
    out[..., 2] = wrap_2pi(np.arctan2(f_in_l[..., 1], f_in_l[..., 0]))
    return out


def relative_pose_from_mark(distance, bearing, azimuth):
    """L's pose in F's frame from a mark measurement: (d cos b, d sin b, wrap(b + pi - a))."""
    d = np.asarray(distance, dtype=float)
    b = np.asarray(bearing, dtype=float)
    a = np.asarray(azimuth, dtype=float)
    shape = np.broadcast_shapes(d.shape, b.shape, a.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = d * np.cos(b)
    out[..., 1] = d * np.sin(b)
    out[..., 2] = wrap_pi(b + np.pi - a)
    return out
