"""A tiny :class:`~backend.simulation._vecenv.BatchTask` for LEARN's tests: two position-
controlled hinges swing a paddle next to a free cube on a plane.

It is independent of the real tasks, so the environment, PPO, runs and replays are
tested on a model whose every number is written here. The "fitness" is the cube's
rotation about the vertical (rad/s), integrated from its angular velocity as in rotate.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco.batch import Batch

TINY_XML = """
<mujoco model="tiny">
  <option timestep="0.004166666666666667" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01"/>
    <body name="base" pos="0 0 0.05">
      <geom type="box" size="0.02 0.02 0.05" density="500"/>
      <body name="l1" pos="0 0 0.05">
        <joint name="j1" type="hinge" axis="0 0 1" range="-1.5 1.5" damping="0.1" armature="0.001"/>
        <geom type="capsule" fromto="0 0 0 0.08 0 0" size="0.01" density="500"/>
        <body name="l2" pos="0.08 0 0">
          <joint name="j2" type="hinge" axis="0 1 0" range="-1.2 1.2" damping="0.1" armature="0.001"/>
          <geom type="capsule" fromto="0 0 0 0.06 0 0" size="0.01" density="500"/>
        </body>
      </body>
    </body>
    <body name="cube" pos="0.1 0.05 0.03">
      <freejoint name="cube_free"/>
      <geom name="cube" type="box" size="0.03 0.03 0.03" density="300"/>
    </body>
  </worldbody>
  <actuator>
    <position name="a1" joint="j1" kp="3" kv="0.1" ctrlrange="-1.5 1.5" forcerange="-0.52 0.52"/>
    <position name="a2" joint="j2" kp="3" kv="0.1" ctrlrange="-1.2 1.2" forcerange="-0.52 0.52"/>
  </actuator>
</mujoco>
"""


def tiny_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(TINY_XML)


class TinyTask:
    """Two joints, a cube; actions are joint targets scaled to the control range."""

    name = "tiny"
    control_dt_s = 1.0 / 30.0
    reward_weights = {"cube_spin": 1.0, "action_rate": -0.01}

    def __init__(self, *, episode_steps: int = 40, fitness_steps: int = 60) -> None:
        self.model = tiny_model()
        self.episode_steps = episode_steps
        self.fitness_steps = fitness_steps
        lo, hi = self.model.actuator_ctrlrange.T
        self._mid, self._half = (hi + lo) / 2, (hi - lo) / 2
        j = self.model.joint("cube_free")
        self._cube_q = int(j.qposadr[0])
        self._cube_v = int(j.dofadr[0])
        self._dt = 0.0

    def bind(self, batch: Batch, *, fitness: bool) -> None:
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.cube_xpos = batch.body("cube").xpos
        self.prev_action = np.zeros((batch.nsim, self.model.nu))
        self._dt = self.control_dt_s

    def reset(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        # Joint start within ±0.2 rad; the cube's position jitters ±5 mm.
        self.qpos[ids, 0:2] = rng.uniform(-0.2, 0.2, size=(len(ids), 2))
        self.qpos[ids, self._cube_q : self._cube_q + 2] += rng.uniform(-0.005, 0.005, size=(len(ids), 2))
        self.ctrl[ids] = self.qpos[ids, 0:2]
        self.prev_action[ids] = 0.0

    def apply_action(self, action: np.ndarray) -> None:
        self.ctrl[:] = self._mid + self._half * action
        self._last_action = action

    def post_step(self) -> None:
        pass

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        cube = self.qpos[:, self._cube_q : self._cube_q + 7]
        policy = np.concatenate([self.qpos[:, 0:2], self.ctrl, cube[:, 0:3]], axis=1)
        critic = np.concatenate([policy, cube[:, 3:7], self.qvel[:, self._cube_v : self._cube_v + 6]], axis=1)
        return policy, critic

    def reward_terms(self, action: np.ndarray) -> dict[str, np.ndarray]:
        rate = np.sum((action - self.prev_action) ** 2, axis=1)
        self.prev_action = action.copy()
        return {"cube_spin": self.qvel[:, self._cube_v + 5], "action_rate": rate}

    def terminated(self) -> np.ndarray:
        return self.cube_xpos[:, 2] < 0.0

    def fitness_progress(self) -> np.ndarray:
        return self.qvel[:, self._cube_v + 5] * self._dt

    def fitness(self, progress_sum: np.ndarray) -> np.ndarray:
        return progress_sum / (self.fitness_steps * self._dt)
