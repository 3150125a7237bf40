"""A hand-made two-joint, two-appendage layout and states built from numbers (no MuJoCo),
for checking task functions against hand-worked values."""

from __future__ import annotations

import numpy as np

from backend.simulation import Layout, SimState

# qpos: j0, j1, object (x y z qw qx qy qz); qvel: j0, j1, object (vx vy vz wx wy wz)
# sensordata: tip/a0_s0 (3), tip/a1_s0 (3), touch/a0_s0 (4), touch/a1_s0 (4), self/a0_s0/a1_s0 (4)
LAYOUT = Layout(
    nq=9,
    nv=8,
    nu=2,
    joint_qpos=np.array([0, 1]),
    joint_dof=np.array([0, 1]),
    obj_qpos=2,
    obj_dof=2,
    ctrl_low=np.array([-1.0, -2.0]),
    ctrl_high=np.array([1.0, 2.0]),
    link_names=("root", "a0_s0", "a1_s0"),
    tip_names=("a0_s0", "a1_s0"),
    appendage_names=("a0_s0", "a1_s0"),
    root_pos_m=np.array([0.0, 0.0, 0.2]),
    root_bottom_z_m=0.15,
    root_top_z_m=0.25,
    object_radius_m=0.03,
    sensors={
        "tip/a0_s0": (0, 3),
        "tip/a1_s0": (3, 3),
        "touch/a0_s0": (6, 4),
        "touch/a1_s0": (10, 4),
        "self/a0_s0/a1_s0": (14, 4),
    },
)


def state(
    *,
    pos=(0.0, 0.0, 0.0),
    quat=(1.0, 0.0, 0.0, 0.0),
    linvel=(0.0, 0.0, 0.0),
    angvel_body=(0.0, 0.0, 0.0),
    q=(0.0, 0.0),
    tip=((0.1, 0.0, 0.0), (0.0, 0.1, 0.0)),  # relative to the object (added to ``pos``)
    touch=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    self_force=(0.0, 0.0, 0.0),
) -> SimState:
    """One environment's state (N = 1)."""
    qpos = np.array([[*q, *pos, *quat]], dtype=float)
    qvel = np.array([[0.0, 0.0, *linvel, *angvel_body]])
    found = [1.0 if np.any(t) else 0.0 for t in touch]
    contacts = [found[0], *touch[0], found[1], *touch[1], float(np.any(self_force)), *self_force]
    tips = [np.add(pos, t) for t in tip]  # the sensors read world positions
    sd = np.array([[*tips[0], *tips[1], *contacts]], dtype=float)
    return SimState(qpos, qvel, sd)


def stack(*states: SimState) -> SimState:
    return SimState(
        np.concatenate([s.qpos for s in states]),
        np.concatenate([s.qvel for s in states]),
        np.concatenate([s.sensordata for s in states]),
    )
