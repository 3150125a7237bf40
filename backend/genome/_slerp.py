"""Walking the genome sphere S³¹: spherical interpolation and uniform random genomes."""

from __future__ import annotations

import numpy as np

LATENT_DIM = 32
"""Length of a genome."""


def check_genomes(z: np.ndarray | list, *, dim: int = LATENT_DIM, name: str = "genome") -> np.ndarray:
    """Validate genomes: (dim,) or (N, dim) finite, non-zero → float64 (N, dim).

    Raises ``ValueError`` naming the problem (wrong length, NaN/inf, zero vector).
    """
    try:
        a = np.asarray(z, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of {dim} numbers") from None
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != dim:
        got = a.shape[-1] if a.ndim >= 1 else 0
        raise ValueError(f"{name} must have {dim} numbers, got {got} (shape {tuple(np.shape(z))})")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    norms = np.linalg.norm(a, axis=1)
    if (norms < 1e-12).any():
        raise ValueError(f"{name} is the zero vector (it has no direction on the sphere)")
    return a


def _unit(z: np.ndarray | list, name: str) -> np.ndarray:
    a = check_genomes(z, name=name)
    if a.shape[0] != 1:
        raise ValueError(f"{name} must be one genome of {LATENT_DIM} numbers, got shape {a.shape}")
    v = a[0]
    return v / np.linalg.norm(v)


def slerp(a: np.ndarray, b: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Great-circle interpolation from ``a`` (t = 0) to ``b`` (t = 1) on S³¹.

    ``a``, ``b``: (32,) genomes (normalised here). ``t`` a number → (32,); an array of
    shape (K,) → (K, 32). Antipodal endpoints have no unique great circle: the path then
    goes through a fixed direction orthogonal to ``a``.
    """
    u, v = _unit(a, "a"), _unit(b, "b")
    tt = np.asarray(t, dtype=np.float64)
    if not np.isfinite(tt).all():
        raise ValueError("t contains NaN or infinite values")
    cos = float(np.clip(u @ v, -1.0, 1.0))
    omega = np.arccos(cos)
    if omega < 1e-7:
        out = np.broadcast_to(u, tt.shape + u.shape).copy()
        return out
    if np.pi - omega < 1e-7:
        # Any orthogonal direction works; take the basis vector least aligned with u.
        e = np.zeros_like(u)
        e[int(np.argmin(np.abs(u)))] = 1.0
        w = e - (e @ u) * u
        w /= np.linalg.norm(w)
        ang = tt[..., None] * np.pi
        return np.cos(ang) * u + np.sin(ang) * w
    s = np.sin(omega)
    wa = np.sin((1 - tt) * omega) / s
    wb = np.sin(tt * omega) / s
    out = wa[..., None] * u + wb[..., None] * v
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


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
    c = c / np.linalg.norm(c, axis=1, keepdims=True)
    fu, fv = uu.ravel(), vv.ravel()
    k = fu.size
    lo = _slerp_rows(np.broadcast_to(c[0], (k, LATENT_DIM)), np.broadcast_to(c[1], (k, LATENT_DIM)), fu)
    hi = _slerp_rows(np.broadcast_to(c[2], (k, LATENT_DIM)), np.broadcast_to(c[3], (k, LATENT_DIM)), fu)
    return _slerp_rows(lo, hi, fv).reshape(uu.shape + (LATENT_DIM,))


def _slerp_rows(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Row-wise slerp of unit rows a, b (K, D) at t (K,) (near-equal rows: a; antipodal
    rows: through a fixed orthogonal direction, as :func:`slerp`)."""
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


def random_genome(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Uniform on S³¹ (normalised standard normal): (32,), or (n, 32) when ``n`` is given."""
    x = rng.standard_normal((1 if n is None else n, LATENT_DIM))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x[0] if n is None else x
