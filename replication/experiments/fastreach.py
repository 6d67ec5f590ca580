"""A compiled greedy policy of the imitation episode (:func:`replication.experiments.recognition.reach`), numba.

Each step of an imitation episode, the greedy policy looks one step ahead: the 8 candidate poses q + ``step_rad`` *
a (:data:`~replication.model.value.ACTIONS`), their palms in the robot's own view (forward kinematics,
:meth:`~replication.sim.geometry.Robot.palm_position`, and the sphere's image-ellipse centre,
:meth:`~replication.sim.geometry.Camera.sphere_ellipse`), their cells (F_hash,
:meth:`~replication.model.value.StateGrid.hash`) and their worth, and takes the first best.  The numpy reference
spends about 1 ms a step on that for 8 points, mostly numpy's own overhead.  This module repeats it as scalar
code: the same formulas term by term, with the 2 x 2 inverse of the ellipse's conic written out.  numpy's matrix
products (BLAS) and inverse (LAPACK) round differently, so the pixels agree to rounding, not bit for bit: at most
1.5e-12 px on 200,000 seeded poses; ``tests/test_reaching.py`` checks 1e-9 px on hypothesis-drawn and seeded poses
within and on the joint limits, for the observer's (scale 2/3) and the demonstrator's (scale 1) body.  Eq. (8) is
:func:`replication.model.fastview._value`, the reference's operations in its order.  Only the choice of action
is taken from here: the recorded path is computed from the poses by the numpy reference.

The worth of a candidate (decision 23): ``interpolated``, eq. (8) at its palm where its cell is in the image and
the pose within the joint limits, else -1; ``cells``, the value of its cell where it is in the image, else -1.  The
first maximum is taken, as ``np.argmax`` takes it (a NaN first).  The next pose is the composer step's,
q + ``step_rad`` * a clipped to the limits (:meth:`~replication.experiments.reaching.KinematicReach.step`), the same
floating-point operations, so where the policy picks the same action every pose is bit for bit the reference's.
The policy does not depend on the touch, so :func:`greedy_poses` runs every step up to the limit in one call, and
the caller cuts the episode at its first touch.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from replication.model.fastview import _value
from replication.model.value import ACTIONS

#: ``policy`` codes of the kernels, in the order of :data:`replication.experiments.recognition.POLICIES`.
POLICY_CODES = {"interpolated": 0, "cells": 1}


class RobotArrays(NamedTuple):
    """What the kernels read of a :class:`~replication.sim.geometry.Robot` (:func:`robot_arrays`)."""

    limits: np.ndarray  # (2, 2) joint limits, rad
    arm: np.ndarray  # upper arm, forearm, the shoulder's local x, y, z, the base's world x, y
    frame: np.ndarray  # (3, 3) the robot frame's rotation in world
    cam: np.ndarray  # (4, 3) the camera's world position, then its rotation's rows
    lens: np.ndarray  # focal length in pixels, half the image width, half its height, the palm's radius


def robot_arrays(robot) -> RobotArrays:
    """The :class:`RobotArrays` of ``robot``."""
    camera = robot.camera
    arm = np.array([robot.upper_arm, robot.forearm, *robot.shoulder_local, *robot.base_xy], float)
    cam = np.vstack([camera.position, camera.rotation]).astype(float)
    lens = np.array([camera.focal_px, camera.width / 2, camera.height / 2, robot.palm_radius], float)
    return RobotArrays(np.ascontiguousarray(robot.joint_limits, float), arm, np.ascontiguousarray(robot.frame, float),
                       np.ascontiguousarray(cam), lens)


@numba.njit(cache=True)
def _palm_pixel(q0, q1, arm, frame, cam, lens):
    """:meth:`Robot.palm_pixels`'s pixel of one pose: the world palm centre, then its sphere's ellipse centre."""
    a12 = q0 + q1
    x = arm[0] * np.cos(q0) + arm[1] * np.cos(a12)
    y = arm[0] * np.sin(q0) + arm[1] * np.sin(a12)
    lx, ly, lz = x + arm[2], y + arm[3], 0.0 + arm[4]
    # to_world: local @ frame.T + (base x, base y, 0)
    px = lx * frame[0, 0] + ly * frame[0, 1] + lz * frame[0, 2] + arm[5]
    py = lx * frame[1, 0] + ly * frame[1, 1] + lz * frame[1, 2] + arm[6]
    pz = lx * frame[2, 0] + ly * frame[2, 1] + lz * frame[2, 2] + 0.0
    # to_camera: (p - position) @ rotation, then (x, -y, -z)
    dx, dy, dz = px - cam[0, 0], py - cam[0, 1], pz - cam[0, 2]
    c0 = dx * cam[1, 0] + dy * cam[2, 0] + dz * cam[3, 0]
    c1 = -(dx * cam[1, 1] + dy * cam[2, 1] + dz * cam[3, 1])
    c2 = -(dx * cam[1, 2] + dy * cam[2, 2] + dz * cam[3, 2])
    # sphere_ellipse: m = c c^T - k I; centre = -inv(m[:2, :2]) m[:2, 2]
    k = c0 * c0 + c1 * c1 + c2 * c2 - lens[3] * lens[3]
    m00, m01, m11 = c0 * c0 - k, c0 * c1, c1 * c1 - k
    b0, b1 = c0 * c2, c1 * c2
    det = m00 * m11 - m01 * m01
    i00, i01, i11 = m11 / det, -m01 / det, m00 / det
    u = lens[0] * -(i00 * b0 + i01 * b1) + lens[1]
    v = lens[0] * -(i01 * b0 + i11 * b1) + lens[2]
    return u, v


@numba.njit(cache=True)
def _palm_pixels(q, arm, frame, cam, lens):
    out = np.empty((q.shape[0], 2))
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1] = _palm_pixel(q[i, 0], q[i, 1], arm, frame, cam, lens)
    return out


def palm_pixels(robot, q: np.ndarray) -> np.ndarray:
    """The compiled palm pixels (n, 2) of joint angles ``q`` (n, 2): :meth:`Robot.palm_pixels`'s first output
    (the ellipse centre) within 1e-9 px (tested)."""
    arrays = robot_arrays(robot)
    return _palm_pixels(np.ascontiguousarray(q, float).reshape(-1, 2), arrays.arm, arrays.frame, arrays.cam,
                        arrays.lens)


@numba.njit(cache=True)
def _cell(u, v, cell_u, cell_v, grid):
    """F_hash of one pixel position: row * grid + column, or -1 outside the image (or not finite)."""
    if not (np.isfinite(u) and np.isfinite(v)):
        return -1
    col = np.floor(u / cell_u)
    row = np.floor(v / cell_v)
    if col < 0 or col >= grid or row < 0 or row >= grid:
        return -1
    return int(row) * grid + int(col)


@numba.njit(cache=True)
def _greedy_action(q0, q1, step, limits, actions, value, padded, policy, cell_u, cell_v, grid,
                   arm, frame, cam, lens):
    """The index into ``actions`` of the greedy policy's move from (q0, q1): the first maximum of the worth."""
    best, best_worth = 0, 0.0
    for a in range(actions.shape[0]):
        c0 = q0 + step * actions[a, 0]
        c1 = q1 + step * actions[a, 1]
        u, v = _palm_pixel(c0, c1, arm, frame, cam, lens)
        cell = _cell(u, v, cell_u, cell_v, grid)
        worth = -1.0
        if policy == 1:
            if cell >= 0:
                worth = value[cell]
        elif (cell >= 0 and c0 >= limits[0, 0] and c0 <= limits[0, 1] and c1 >= limits[1, 0]
              and c1 <= limits[1, 1]):
            worth = _value(padded, u, v, cell_u, cell_v, grid)
        if a == 0:
            best, best_worth = 0, worth
        elif not np.isnan(best_worth) and (worth > best_worth or np.isnan(worth)):
            best, best_worth = a, worth
    return best


@numba.njit(cache=True)
def _greedy_poses(q0, q1, max_steps, step, limits, actions, value, padded, policy, cell_u, cell_v, grid,
                  arm, frame, cam, lens):
    """Poses (max_steps + 1, 2) from (q0, q1) under the greedy policy, each q + step * action clipped."""
    poses = np.empty((max_steps + 1, 2))
    poses[0, 0], poses[0, 1] = q0, q1
    for t in range(max_steps):
        a = _greedy_action(q0, q1, step, limits, actions, value, padded, policy, cell_u, cell_v, grid,
                           arm, frame, cam, lens)
        q0 = min(max(q0 + step * actions[a, 0], limits[0, 0]), limits[0, 1])
        q1 = min(max(q1 + step * actions[a, 1], limits[1, 0]), limits[1, 1])
        poses[t + 1, 0], poses[t + 1, 1] = q0, q1
    return poses


def greedy_action(arrays: RobotArrays, mdp, value: np.ndarray, padded: np.ndarray, q: np.ndarray,
                  policy: str) -> int:
    """The compiled policy's move from joint angles ``q``, an index into :data:`~replication.model.value.ACTIONS`:
    :func:`replication.experiments.recognition.greedy_action`'s (its reference) wherever the candidates' worths
    are not within rounding of a tie (tested)."""
    cell_u, cell_v = (float(c) for c in mdp.grid.cell_px)
    return int(_greedy_action(float(q[0]), float(q[1]), float(mdp.step_rad), arrays.limits, ACTIONS,
                              np.ascontiguousarray(value, float), np.ascontiguousarray(padded, float),
                              POLICY_CODES[policy], cell_u, cell_v, int(mdp.grid.grid), arrays.arm, arrays.frame,
                              arrays.cam, arrays.lens))


def greedy_poses(arrays: RobotArrays, mdp, value: np.ndarray, padded: np.ndarray, q_start: np.ndarray, max_steps: int,
                 policy: str) -> np.ndarray:
    """The poses (max_steps + 1, 2) of the greedy policy of ``value`` from ``q_start``, ignoring the touch: row t
    is the pose after t steps.  ``arrays``: :func:`robot_arrays` of the reaching robot; ``padded``:
    ``mdp.grid.pad(value)``; ``policy``: one of :data:`POLICY_CODES`."""
    grid = mdp.grid
    cell_u, cell_v = (float(c) for c in grid.cell_px)
    return _greedy_poses(float(q_start[0]), float(q_start[1]), int(max_steps), float(mdp.step_rad),
                         arrays.limits, ACTIONS, np.ascontiguousarray(value, float),
                         np.ascontiguousarray(padded, float), POLICY_CODES[policy], cell_u, cell_v, int(grid.grid),
                         arrays.arm, arrays.frame, arrays.cam, arrays.lens)
