"""The ``screen`` tier: no learning, predictive sampling (as MuJoCo MPC) on the task's own
reward, on the real simulator, over a shortened window.

Each re-plan samples ``n_samples`` perturbations (σ ``sigma_rad``) of a nominal plan of
``n_knots`` joint-target knots spanning ``horizon_s`` (the nominal itself is one of them),
rolls them all out with ``mujoco.rollout`` from the current state, scores each by the
task's reward summed over its horizon (with the goal scheme and early ends simulated, a
drop costs the drop term and ends the sum), keeps the best as the nominal, and executes
its first ``replan_every`` control steps. Fitness is the task's fitness over the whole
window, with nothing reset: the net rotation of the object integrated at every physics
step (a spin-and-drop scores the rotation it made before the drop and nothing after), or
the seconds held under the pulling force.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from backend.simulation._model import SimState
from backend.simulation._setup import Setup

SCREEN_OBJECT = "cube_6cm"
"""The object the screen tier uses unless the task's ``objects`` is overridden (one object
keeps it to seconds; the setup settles only what it simulates)."""


@dataclass(frozen=True)
class ScreenConfig:
    """Predictive sampling (every field a reason)."""

    n_samples: int = 16
    """Rollouts per re-plan (the spike: 0.35-1.2 wall s per simulated s at 16 on 2 cores)."""
    horizon_s: float = 0.3
    """Planning horizon: about one finger stroke."""
    n_knots: int = 3
    """Spline knots over the horizon (linear interpolation between them)."""
    sigma_rad: float = 0.3
    """Perturbation of each knot, rad (MuJoCo MPC's default scale for position targets)."""
    replan_every: int = 4
    """Control steps executed between re-plans."""
    nthread: int = 2
    """Rollout threads."""


@dataclass(frozen=True)
class ScreenResult:
    fitness: float
    terms: dict[str, float]
    """Per-term weighted reward means over the executed control steps."""
    seconds: float
    details: dict
    trajectory: np.ndarray | None = None
    """(n_control_steps + 1, nstate) executed states from the start (``record=True``), else None."""


def _knot_ctrl(knots: np.ndarray, n_steps: int, horizon_steps: int) -> np.ndarray:
    """(S, K, nu) knots spanning ``horizon_steps`` control steps -> (S, n_steps, nu) targets."""
    k = knots.shape[1]
    t = np.arange(n_steps) * (k - 1) / max(horizon_steps - 1, 1)
    i = np.clip(np.floor(t).astype(int), 0, k - 2)
    f = np.clip(t - i, 0.0, 1.0)[None, :, None]
    return knots[:, i] * (1 - f) + knots[:, i + 1] * f


def screen(
    setup: Setup,
    *,
    seed: int = 0,
    config: ScreenConfig | None = None,
    window_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    record: bool = False,
) -> ScreenResult:
    """Run the screen controller on the setup's first object model (module docstring);
    ``progress("screen", fraction)`` after each re-plan; ``record`` keeps the executed
    full-physics state at every control step (``ScreenResult.trajectory``)."""
    import mujoco
    import mujoco.rollout

    cfg = config or ScreenConfig()
    task, lay = setup.task, setup.layout
    model = setup.models[0]
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    sub = int(round(task.control_dt_s / model.opt.timestep))
    dt = model.opt.timestep
    window = float(window_s if window_s is not None else task.config.screen_window_s)
    n_ctrl = int(round(window / task.control_dt_s))
    h_steps = max(2, int(round(cfg.horizon_s / task.control_dt_s)))
    obj_body = model.body("object").id
    spec = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    datas = [mujoco.MjData(model) for _ in range(cfg.nthread)]
    state = setup.initial_state[:1].copy()
    s0 = SimState.from_rollout(model, state, np.zeros((1, model.nsensordata)))
    ts = task.init_state(lay, s0, setup.q0, rng)
    nominal = np.tile(setup.q0, (cfg.n_knots, 1))
    lo, hi = lay.ctrl_low, lay.ctrl_high
    integral = 0.0
    term_sums: dict[str, float] = {}
    n_exec = 0
    ended_at = None
    rollout_s = 0.0
    k = 0
    frames = [state[0].copy()] if record else []
    while k < n_ctrl:
        # --- plan
        knots = nominal[None] + cfg.sigma_rad * rng.normal(size=(cfg.n_samples, cfg.n_knots, lay.nu))
        knots[0] = nominal
        knots = np.clip(knots, lo, hi)
        ctrl_steps = _knot_ctrl(knots, h_steps, h_steps)  # (S, h, nu)
        force = task.applied_force(lay, ts, fitness=True)
        xfrc = np.zeros((cfg.n_samples, h_steps * sub, model.nbody * 6))
        if force is not None:
            xfrc[:, :, obj_body * 6 : obj_body * 6 + 6] = force[0]
        ctrl_phys = np.repeat(ctrl_steps, sub, axis=1)
        t1 = time.perf_counter()
        st, sd = mujoco.rollout.rollout(
            model,
            datas,
            np.repeat(state, cfg.n_samples, axis=0),
            np.concatenate([ctrl_phys, xfrc], axis=2),
            control_spec=spec,
        )
        rollout_s += time.perf_counter() - t1
        score = np.zeros(cfg.n_samples)
        alive = np.ones(cfg.n_samples, dtype=bool)
        tsp = {key: np.repeat(v, cfg.n_samples, axis=0) for key, v in ts.items()}
        for j in range(h_steps):
            sj = SimState.from_rollout(model, st[:, (j + 1) * sub - 1], sd[:, (j + 1) * sub - 1])
            a = (ctrl_steps[:, j] - setup.q0) / task.config.action_scale_rad
            term = task.terminated(lay, sj, tsp)
            r, _ = task.reward(lay, sj, tsp, a, ctrl_steps[:, j], terminated=term & alive)
            score += np.where(alive, r, 0.0)
            alive &= ~term
            tsp = task.advance(lay, sj, tsp, np.full(cfg.n_samples, (k + j + 1) * task.control_dt_s))
        best = int(np.argmax(score))
        # --- execute the best plan's first control steps on the real system
        n_do = min(cfg.replan_every, n_ctrl - k)
        do_ctrl = ctrl_steps[best : best + 1, :n_do]
        xr = np.zeros((1, n_do * sub, model.nbody * 6))
        if force is not None:
            xr[:, :, obj_body * 6 : obj_body * 6 + 6] = force[0]
        str_, sdr = mujoco.rollout.rollout(
            model,
            datas[:1],
            state,
            np.concatenate([np.repeat(do_ctrl, sub, axis=1), xr], axis=2),
            control_spec=spec,
        )
        every = SimState.from_rollout(model, str_[0], sdr[0])
        tsr = {key: np.repeat(v, len(every.qpos), axis=0) for key, v in ts.items()}
        integral += float(np.sum(task.fitness_rate(lay, every, tsr)) * dt)
        for j in range(n_do):
            idx = (j + 1) * sub - 1
            sj = SimState.from_rollout(model, str_[:, idx], sdr[:, idx])
            a = (do_ctrl[:, j] - setup.q0) / task.config.action_scale_rad
            term = task.terminated(lay, sj, ts)
            first_end = term & (ended_at is None)  # the drop term counts once, at the early end
            _, terms = task.reward(lay, sj, ts, a, do_ctrl[:, j], terminated=first_end)
            for name, v in terms.items():
                term_sums[name] = term_sums.get(name, 0.0) + float(v[0])
            n_exec += 1
            if term[0] and ended_at is None:
                ended_at = (k + j + 1) * task.control_dt_s  # recorded, not reset: fitness runs on
            ts = task.advance(lay, sj, ts, np.full(1, (k + j + 1) * task.control_dt_s))
        state = str_[:, -1].copy()
        if record:
            frames += [str_[0, (j + 1) * sub - 1].copy() for j in range(n_do)]
        # shift the nominal plan by the executed steps
        shifted = _knot_ctrl(knots[best : best + 1], h_steps + n_do, h_steps)[0, n_do:]
        nominal = shifted[np.linspace(0, h_steps - 1, cfg.n_knots).round().astype(int)]
        k += n_do
        if progress is not None:
            progress("screen", k / n_ctrl)
    fitness = float(task.fitness_from_integral(np.array([integral]), window)[0])
    seconds = time.perf_counter() - t0
    return ScreenResult(
        fitness=fitness,
        terms={name: v / max(n_exec, 1) for name, v in term_sums.items()},
        seconds=seconds,
        details={
            "window_s": window,
            "object": setup.object_names[0],
            "integral": integral,
            "first_early_end_s": ended_at,
            "rollout_seconds": rollout_s,
            "config": cfg.__dict__,
        },
        trajectory=np.array(frames) if record else None,
    )
