"""The genome sphere S³¹, in one place: checking a genome, projecting onto the sphere,
great-circle interpolation (slerp, the four-corner pad), nudges and uniform random genomes.

Every layer that takes a genome from outside (the CLI, the API, the studio, evolution's
CMA-ES samples) checks it with :func:`check_genome` / :func:`check_genomes`, so a bad
genome gets the same one-line ``ValueError`` everywhere. Any finite vector that is not
all zeros names a point: it is divided by its largest magnitude *before* its norm is
taken, so ``[1e154] * 32`` or ``[1.7e308] * 32`` do not overflow to ``inf`` and
``[1e-160] * 32`` does not underflow to a "zero" norm.
"""

from __future__ import annotations

import numpy as np

LATENT_DIM = 32
"""Length of a genome z (a point on the unit sphere S³¹)."""


def _as_rows(z: np.ndarray | list, dim: int, name: str) -> tuple[np.ndarray, bool]:
    """``z`` as float64 rows (N, dim) and whether it was one genome; raises ``ValueError``."""
    try:
        raw = np.asarray(z)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of {dim} numbers") from None
    # Strings, None and mixed objects are not numbers even where float() would take them.
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a list of {dim} numbers")
    a = raw.astype(np.float64)
    single = a.ndim == 1
    if single:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != dim:
        got = a.shape[-1] if a.ndim >= 1 else 0
        raise ValueError(f"{name} must have {dim} numbers, got {got} (shape {tuple(raw.shape)})")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return a, single


def _peaks(a: np.ndarray, name: str) -> np.ndarray:
    """Largest magnitude of each row (N, 1); raises ``ValueError`` for a zero row."""
    peak = np.abs(a).max(axis=1, keepdims=True) if a.size else np.ones((len(a), 1))
    if (peak == 0).any():
        raise ValueError(f"{name} is the zero vector (it has no direction on the sphere)")
    return peak


def _unit_rows(a: np.ndarray, name: str) -> np.ndarray:
    """Finite rows (N, D) → unit rows (N, D); scaling by the largest magnitude first."""
    peak = _peaks(a, name)
    s = a / peak  # entries in [-1, 1], at least one of magnitude 1: the norm is in [1, sqrt(D)]
    return s / np.linalg.norm(s, axis=1, keepdims=True)


def check_genomes(z: np.ndarray | list, *, dim: int = LATENT_DIM, name: str = "genome") -> np.ndarray:
    """Genomes ``z`` (dim,) or (N, dim), checked → rows (N, dim) float64, *not* rescaled.

    Raises ``ValueError`` naming the problem (not numbers, wrong length, NaN/inf, zero).
    The rows keep their scale for the latents that are not a sphere (the ``no_sphere``
    and ``vae`` ablations); :func:`project_to_sphere` puts them on S³¹.
    """
    a, _ = _as_rows(z, dim, name)
    _peaks(a, name)
    return a


def check_genome(z: np.ndarray | list, *, name: str = "genome") -> np.ndarray:
    """One genome → its point on S³¹, (32,) float64; ``ValueError`` names the problem."""
    a, _ = _as_rows(z, LATENT_DIM, name)
    if a.shape[0] != 1:
        raise ValueError(f"{name} must be one genome of {LATENT_DIM} numbers, got shape {a.shape}")
    return _unit_rows(a, name)[0]


def project_to_sphere(z: np.ndarray | list, *, dim: int = LATENT_DIM, name: str = "genome") -> np.ndarray:
    """Radial projection onto the unit sphere, keeping the shape: (dim,) → (dim,), (N, dim) → (N, dim).

    The one projection every caller uses (decode's normalisation, CMA-ES samples, pasted
    genomes); raises ``ValueError`` as :func:`check_genomes`.
    """
    a, single = _as_rows(z, dim, name)
    u = _unit_rows(a, name)
    return u[0] if single else u


def slerp(a: np.ndarray, b: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Great-circle interpolation from ``a`` (t = 0) to ``b`` (t = 1) on S³¹.

    ``a``, ``b``: (32,) genomes (normalised here). ``t`` a number → (32,); an array of
    shape (K,) → (K, 32). Antipodal endpoints have no unique great circle: the path then
    goes through a fixed direction orthogonal to ``a``.
    """
    u, v = check_genome(a, name="a"), check_genome(b, name="b")
    tt = np.asarray(t, dtype=np.float64)
    if not np.isfinite(tt).all():
        raise ValueError("t contains NaN or infinite values")
    flat = tt.reshape(-1)
    k = flat.size
    out = _slerp_rows(np.broadcast_to(u, (k, LATENT_DIM)), np.broadcast_to(v, (k, LATENT_DIM)), flat)
    return out.reshape(tt.shape + (LATENT_DIM,))


def slerp4(corners: np.ndarray, u: float | np.ndarray, v: float | np.ndarray) -> np.ndarray:
    """Bilinear interpolation on the sphere for a 2-D pad.

    ``corners`` (4, 32): c00 (u=0, v=0), c10 (u=1, v=0), c01 (u=0, v=1), c11 (u=1, v=1).
    The point is ``slerp(slerp(c00, c10, u), slerp(c01, c11, u), v)``, so each edge of
    the pad is a great-circle arc between its corners. ``u``, ``v`` numbers → (32,);
    arrays of one shape S → S + (32,).
    """
    c = check_genomes(corners, name="corners")
    if c.shape[0] != 4:
        raise ValueError(f"corners must be 4 genomes, got {c.shape[0]}")
    uu, vv = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    if not (np.isfinite(uu).all() and np.isfinite(vv).all()):
        raise ValueError("u and v must be finite")
    fu, fv = uu.ravel(), vv.ravel()
    k = fu.size
    lo = _slerp_rows(np.broadcast_to(c[0], (k, LATENT_DIM)), np.broadcast_to(c[1], (k, LATENT_DIM)), fu)
    hi = _slerp_rows(np.broadcast_to(c[2], (k, LATENT_DIM)), np.broadcast_to(c[3], (k, LATENT_DIM)), fu)
    return _slerp_rows(lo, hi, fv).reshape(uu.shape + (LATENT_DIM,))


def _slerp_rows(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Row-wise slerp of unit rows a, b (K, D) at t (K,) (near-equal rows: a; antipodal
    rows: through a fixed orthogonal direction, a half turn over t in [0, 1])."""
    cos = np.clip(np.einsum("kd,kd->k", a, b), -1.0, 1.0)
    omega = np.arccos(cos)
    same = omega < 1e-7
    anti = np.pi - omega < 1e-7
    # Antipodal rows: replace b by a unit vector orthogonal to a and go a half turn.
    e = np.zeros_like(a)
    e[np.arange(len(a)), np.argmin(np.abs(a), axis=1)] = 1.0
    w = e - np.einsum("kd,kd->k", e, a)[:, None] * a
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    b_eff = np.where(anti[:, None], w, b)
    om = np.where(anti, np.pi / 2, omega)
    tt = np.where(anti, 2 * t, t)
    s = np.sin(np.where(same, 1.0, om))
    wa = np.where(same, 1.0, np.sin((1 - tt) * om) / s)
    wb = np.where(same, 0.0, np.sin(tt * om) / s)
    out = wa[:, None] * a + wb[:, None] * b_eff
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def nudge(z: np.ndarray, direction: np.ndarray, angle_rad: float) -> np.ndarray:
    """Move the genome ``z`` by ``angle_rad`` along the great circle toward ``direction``.

    ``z``, ``direction``: (32,) (any finite scale). Only the part of ``direction`` tangent
    to the sphere at ``z`` counts; the result is ``cos(θ) z + sin(θ) d`` with ``d`` that
    unit tangent, so it lies exactly ``|θ|`` radians from ``z`` on S³¹ → (32,) float64.
    Raises ``ValueError`` if ``direction`` is zero or parallel to ``z``.
    """
    u = check_genome(z, name="genome")
    d = check_genome(direction, name="nudge direction")
    theta = float(angle_rad)
    if not np.isfinite(theta):
        raise ValueError("the nudge angle must be finite")
    tangent = d - (d @ u) * u
    n = np.linalg.norm(tangent)
    if n < 1e-9:
        raise ValueError("that direction is parallel to the genome: a nudge along it does not move it")
    out = np.cos(theta) * u + np.sin(theta) * (tangent / n)
    return out / np.linalg.norm(out)


def random_genome(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Uniform on S³¹ (normalised standard normal): (32,), or (n, 32) when ``n`` is given."""
    x = rng.standard_normal((1 if n is None else n, LATENT_DIM))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x[0] if n is None else x
