"""Rotate (paper Appx. "Task Details", Rotate): root facing up, the object on the root,
turned about the vertical.

A goal orientation starts at the object's and advances 22.5° about the world z axis each
time it is reached. Fitness: the net rotation rate about z (the integral of the object's
world angular velocity z over the window, divided by its length; a quaternion twist angle
would break once the object tumbles), over a window in which nothing ends early.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from backend.simulation._model import Layout, Mount, SimState
from backend.simulation._quat import axis_angle_quat, quat_angle, quat_mul, quat_rotate, yaw_quat
from backend.simulation._task import Task, TaskConfig, TaskState, register

ROTATE_WEIGHTS = MappingProxyType(
    {
        "rotation_toward_goal": 1.0,
        "goal_reached": 250.0,
        "steady_rotation": 1.0,
        "object_displacement": -10.0,
        "object_drift": -0.1,
        "action_magnitude": -2e-4,
        "pose_deviation": -0.1,
        "drop": -10.0,
    }
)
"""The paper's Table "Reward terms of the rotate task"."""


@dataclass(frozen=True)
class RotateConfig(TaskConfig):
    """Rotate: the paper's setup; every field a reason."""

    fitness_window_s: float = 30.0
    """The paper's 30 s fitness window."""
    goal_step_rad: float = float(np.deg2rad(22.5))
    """Goal advance about +z each time the goal is reached (paper: 22.5°)."""
    goal_tolerance_rad: float = 0.2
    """A goal is reached when the orientation error is at most this (the reward table's 0.2)."""
    steady_low_rad_s: float = 0.25
    """Lower bound of the "steady rotation" band of ω_z (reward table)."""
    steady_high_rad_s: float = 1.5
    """Upper bound of that band (reward table)."""
    drift_free_m: float = 0.03
    """Displacement the "object drift" term allows for free (reward table's 0.03)."""
    fall_below_m: float = 0.04
    """The object has fallen off the root when its centre is this far below its start."""
    max_tilt_rad: float = float(np.deg2rad(60.0))
    """The object tipped over when its start-up axis tilts more than this."""
    max_drift_m: float = 0.08
    """The object drifted too far when it is this far from its start."""
    weights: dict = field(default_factory=lambda: dict(ROTATE_WEIGHTS))
    """Reward term -> weight (the paper's rotate table)."""


@register
class Rotate(Task):
    name = "rotate"
    config_cls = RotateConfig
    config: RotateConfig
    uses_sensors = False  # object state and joints only

    def mounts(self, *, root_extent_z_m: float = 0.0, object_height_m: float = 0.0) -> list[Mount]:
        """Root up, and tilted 10° about x or y (a tilted palm can cradle an object that
        rolls off a level dome)."""
        tilt = np.deg2rad(10.0)
        return [
            Mount("up", (1.0, 0.0, 0.0, 0.0)),
            Mount("up_tilt_x", tuple(axis_angle_quat(np.array([1.0, 0.0, 0.0]), tilt))),
            Mount("up_tilt_y", tuple(axis_angle_quat(np.array([0.0, 1.0, 0.0]), tilt))),
        ]

    def init_state(self, lay: Layout, state: SimState, q0: np.ndarray, rng: np.random.Generator) -> TaskState:
        q = state.object_quat(lay).copy()
        return {
            "q0": np.tile(q0, (state.n, 1)),
            "p0": state.object_pos(lay).copy(),
            "q_start": q,
            "goal": quat_mul(yaw_quat(np.full(state.n, self.config.goal_step_rad)), q),
            "goals_reached": np.zeros(state.n),
        }

    def _theta(self, lay: Layout, state: SimState, ts: TaskState) -> np.ndarray:
        return quat_angle(state.object_quat(lay), ts["goal"])

    def advance(self, lay: Layout, state: SimState, ts: TaskState, time_s: np.ndarray) -> TaskState:
        reached = self._theta(lay, state, ts) <= self.config.goal_tolerance_rad
        if not reached.any():
            return ts
        out = dict(ts)
        step = yaw_quat(np.where(reached, self.config.goal_step_rad, 0.0))
        out["goal"] = quat_mul(step, ts["goal"])
        out["goals_reached"] = ts["goals_reached"] + reached
        return out

    def observe(self, lay: Layout, state: SimState, ts: TaskState, prev_ctrl: np.ndarray) -> np.ndarray:
        """[joint angles (nu), previous targets (nu), object position - start (3), object
        quaternion (4), goal quaternion (4), object linear (3) and angular (3) velocity]."""
        return np.concatenate(
            [
                state.joint_q(lay),
                prev_ctrl,
                state.object_pos(lay) - ts["p0"],
                state.object_quat(lay),
                ts["goal"],
                state.object_linvel(lay),
                state.object_angvel(lay),
            ],
            axis=1,
        )

    def reward_terms(
        self, lay: Layout, state: SimState, ts: TaskState, action: np.ndarray, ctrl: np.ndarray
    ) -> dict[str, np.ndarray]:
        c = self.config
        theta = self._theta(lay, state, ts)
        disp = np.linalg.norm(state.object_pos(lay) - ts["p0"], axis=1)
        wz = state.object_angvel(lay)[:, 2]
        return {
            "rotation_toward_goal": 1.0 / (np.abs(theta) + 0.1),
            "goal_reached": (np.abs(theta) <= c.goal_tolerance_rad).astype(np.float64),
            "steady_rotation": ((wz > c.steady_low_rad_s) & (wz < c.steady_high_rad_s)).astype(np.float64),
            "object_displacement": disp,
            "object_drift": np.maximum(disp - c.drift_free_m, 0.0),
            "action_magnitude": np.sum(action * action, axis=1),
            "pose_deviation": np.sum((ctrl - ts["q0"]) ** 2, axis=1),
        }

    def terminated(self, lay: Layout, state: SimState, ts: TaskState) -> np.ndarray:
        c = self.config
        p = state.object_pos(lay)
        fell = p[:, 2] < ts["p0"][:, 2] - c.fall_below_m
        up_now = quat_rotate(state.object_quat(lay), np.tile([0.0, 0.0, 1.0], (state.n, 1)))
        up_start = quat_rotate(ts["q_start"], np.tile([0.0, 0.0, 1.0], (state.n, 1)))
        tilt = np.arccos(np.clip(np.sum(up_now * up_start, axis=1), -1.0, 1.0))
        drift = np.linalg.norm(p - ts["p0"], axis=1) > c.max_drift_m
        return fell | (tilt > c.max_tilt_rad) | drift

    def fitness_rate(self, lay: Layout, state: SimState, ts: TaskState) -> np.ndarray:
        """ω_z of the object, world frame (rad/s), while it is on the root (not fallen, tipped
        or drifted off): its integral is the net rotation in hand. An object spinning as it
        falls, or tumbling on the floor, adds nothing, so a spin-and-drop scores only what it
        turned before the drop."""
        return np.where(self.terminated(lay, state, ts), 0.0, state.object_angvel(lay)[:, 2])
