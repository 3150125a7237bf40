"""The paper's evaluation of a latent genome (Appx. D, Table "Ablation of the latent genome").

On the held-out test set (``n_test`` designs, default 2,000):

- ``appendage_accuracy`` / ``joint_accuracy``: share of designs decoded (greedy, grammar
  masking only) from their own genome with the original's number of appendages / joints;
- ``validity``: share of those decoded designs that are geometrically valid (compiled at
  128³: nothing outside the grid, no two appendages overlapping);
- ``validity_geometric_masking``: the same with geometric masking on while decoding;
- ``recall_at_1``: share of augmented copies (the training augmentations without segment
  removal) whose nearest genome among the encoded originals is their own original;
- ``edit_rho``: for each design, up to four distal segments are removed one at a time
  (each time the terminal segment of a random appendage that has ≥ 2); the Spearman
  correlation between the number removed (1..k, k ≥ 2) and the genetic distance from the
  original, averaged over designs (its standard deviation is reported beside it).

On the topology set (4,500 designs: 17 topologies, 900 per appendage count):

- ``topology_10nn_accuracy``: share of designs whose topology equals the most common
  topology among the *decoded* designs of their 10 nearest genomes (self excluded);
- ``length_10nn_r`` / ``volume_10nn_r``: Pearson r between each design's total appendage
  length / body volume and the mean of its 10 nearest genomes' true values.

Distances are Euclidean in genome space (on the sphere, a monotone function of the
cosine similarity).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from scipy import stats

from backend.compiler import VALIDITY_RESOLUTION, compile_design
from backend.design import Design
from backend.genome._data import load_split
from backend.genome._decoded import DecodedEvalConfig, evaluate_decoded
from backend.genome._model import GenomeModel
from backend.genome._tokens import tokens_to_design

METRIC_KEYS = (
    "appendage_accuracy",
    "joint_accuracy",
    "validity",
    "validity_geometric_masking",
    "recall_at_1",
    "edit_rho",
    "topology_10nn_accuracy",
    "length_10nn_r",
    "volume_10nn_r",
)
"""The keys of ``morpho genome eval --json``, in the paper's column order."""

DECODE_BATCH = 256
"""Rows decoded together with grammar masking only: per-step overhead dominates on CPU, so a
large batch is cheaper per design (77 ms at 256 against 113 ms at 64, measured)."""
GEOMETRIC_DECODE_BATCH = 64
"""With geometric masking the mask's cost grows faster than linearly in rows (233 ms per
design at 256 against 181 ms at 64), so batches stay at 64."""

PAPER_ROWS = {
    "Ours (2M)": (1.00, 0.96, 0.82, None, 1.00, 0.97, 0.92, 0.97, 0.91),
    "Ours (200k)": (1.00, 0.84, 0.65, None, 1.00, 0.99, 0.76, 0.96, 0.90),
}
"""The paper's rows in :data:`METRIC_KEYS` order (it has no geometric-masking column)."""


def pairwise_sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, D), (M, D) → (N, M) squared Euclidean distances."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2 * a @ b.T
    return np.maximum(d, 0.0)


def recall_at_1(originals: np.ndarray, copies: np.ndarray) -> float:
    """Share of ``copies[i]`` whose nearest row of ``originals`` is row i."""
    return float(np.mean(pairwise_sq_dist(copies, originals).argmin(1) == np.arange(len(copies))))


def knn(z: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of each row's k nearest other rows (nearest first)."""
    if len(z) <= k:
        raise ValueError(f"{len(z)} genomes are too few for {k} neighbours")
    d = pairwise_sq_dist(z, z)
    np.fill_diagonal(d, np.inf)
    idx = np.argpartition(d, k, axis=1)[:, :k]
    order = np.take_along_axis(d, idx, 1).argsort(1)
    return np.take_along_axis(idx, order, 1)


def topology_knn_accuracy(neighbours: np.ndarray, true: list, decoded: list) -> float:
    """Share of i with ``true[i]`` == the most common of ``decoded[j]`` over its neighbours j
    (ties: the topology met first among the nearest)."""
    hits = [
        Counter(decoded[j] for j in row).most_common(1)[0][0] == true[i] for i, row in enumerate(neighbours)
    ]
    return float(np.mean(hits))


def knn_pearson(neighbours: np.ndarray, values: np.ndarray) -> float:
    """Pearson r between ``values`` and the mean of each row's neighbours' values."""
    est = values[neighbours].mean(1)
    return float(stats.pearsonr(values, est).statistic)


def remove_distal(design: Design, n: int, rng: np.random.Generator) -> list[Design]:
    """Copies with 1, 2, … up to ``n`` distal segments removed, one more each time (each
    removal takes the terminal segment of a random appendage that still has ≥ 2)."""
    chains = [list(c) for c in design.appendages]
    out = []
    for _ in range(n):
        can = [a for a, c in enumerate(chains) if len(c) >= 2]
        if not can:
            break
        chains[int(rng.choice(can))].pop()
        out.append(dataclasses.replace(design, appendages=tuple(tuple(c) for c in chains)))
    return out


def edit_rho(base: np.ndarray, edited: list[np.ndarray]) -> np.ndarray:
    """Per design: Spearman ρ of (1..k) vs distance of ``edited[i]`` (k, D) from ``base[i]``;
    designs with fewer than two edits or constant distances are NaN."""
    out = np.full(len(base), np.nan)
    for i, e in enumerate(edited):
        if len(e) < 2:
            continue
        dist = np.linalg.norm(e - base[i], axis=1)
        if np.ptp(dist) == 0:
            continue
        out[i] = stats.spearmanr(np.arange(1, len(e) + 1), dist).statistic
    return out


def _same_topology(a: list[Design], b: list[Design]) -> np.ndarray:
    """(N,) bool: design i of ``a`` and of ``b`` have the same topology."""
    return np.array([x.topology == y.topology for x, y in zip(a, b, strict=True)])


def _geometric_valid(designs: list[Design]) -> np.ndarray:
    return np.array([compile_design(d, resolution=VALIDITY_RESOLUTION).geometric_valid for d in designs])


def _decoded(
    model: GenomeModel, z: np.ndarray, *, geometric: bool, plan_topology: bool = False
) -> list[Design]:
    """Greedy decodes of ``z``, in the batch size that is cheapest for the masking."""
    batch = GEOMETRIC_DECODE_BATCH if geometric else DECODE_BATCH
    tokens = model.decode_tokens(
        z, geometric_masking=geometric, batch_size=batch, plan_topology=plan_topology
    )
    return [tokens_to_design(s) for s in tokens]


def _reconstruction_rows(
    designs: list[Design], dec: list[Design], geo: list[Design]
) -> dict[str, np.ndarray]:
    """Per design (N,) bool, from its decodes with grammar masking only (``dec``) and with
    geometric masking (``geo``): appendage count, joint count and topology kept, valid,
    valid with geometric masking, and valid *and* same topology with geometric masking
    (what a user of encode → decode gets)."""
    valid_geo = _geometric_valid(geo)
    return {
        "appendage_accuracy": np.array(
            [a.n_appendages == b.n_appendages for a, b in zip(designs, dec, strict=True)]
        ),
        "joint_accuracy": np.array([a.n_joints == b.n_joints for a, b in zip(designs, dec, strict=True)]),
        "topology_accuracy_reconstruction": _same_topology(designs, dec),
        "validity": _geometric_valid(dec),
        "validity_geometric_masking": valid_geo,
        "valid_same_topology_geometric_masking": valid_geo & _same_topology(designs, geo),
    }


def _shares(rows: dict[str, np.ndarray], take: slice | np.ndarray = slice(None)) -> dict[str, float]:
    """Mean of each per-design row over the designs ``take`` selects (a slice or a mask)."""
    return {k: float(np.mean(v[take])) for k, v in rows.items()}


def _split_by_original_validity(designs: list[Design], rows: dict[str, np.ndarray]) -> dict:
    """The reconstruction shares over the test designs that are geometrically valid themselves
    and over those that are not (sampled designs leave the grid or overlap ~60 % of the time;
    a body that does not fit can keep its topology under geometric masking only by changing
    shape, so the two groups answer different questions)."""
    ok = _geometric_valid(designs)
    out: dict = {"share_valid": float(ok.mean())}
    for name, sel in (("valid", ok), ("invalid", ~ok)):
        out[name] = {"n": int(sel.sum()), **(_shares(rows, sel) if sel.any() else {})}
    return out


@dataclass(frozen=True)
class GenomeEval:
    """The result of :func:`evaluate`."""

    metrics: Mapping[str, float]
    """The nine paper metrics, :data:`METRIC_KEYS` in order (``morpho genome eval --json``)."""
    details: Mapping[str, Any]
    """Everything beside them: reconstruction splits, best-of, topology head, the measures on
    decoded bodies (``decoded``), set sizes, timings (``OUT.details.json``)."""

    def __post_init__(self) -> None:
        if tuple(self.metrics) != METRIC_KEYS:
            raise ValueError(f"metrics must have the keys {METRIC_KEYS}, got {tuple(self.metrics)}")
        object.__setattr__(self, "metrics", MappingProxyType(dict(self.metrics)))
        object.__setattr__(self, "details", MappingProxyType(dict(self.details)))

    def to_dict(self) -> dict[str, Any]:
        """``{"metrics": {...}, "details": {...}}`` as plain JSON-ready dicts."""
        return {"metrics": dict(self.metrics), "details": dict(self.details)}


def evaluate(
    model: GenomeModel,
    *,
    data_root: str | Path,
    n_test: int = 2000,
    n_edit: int | None = None,
    n_topology: int | None = None,
    best_of: int = 8,
    n_best_of: int = 200,
    n_topology_head: int = 500,
    decoded: DecodedEvalConfig | None = None,
    seed: int = 0,
    log=None,
) -> GenomeEval:
    """All metrics of the module docstring, as a :class:`GenomeEval` (metrics and details).

    ``details`` adds the share of reconstructions with the original's topology (grammar
    masking only) and the share that are valid *and* keep the topology with geometric
    masking (the studio's and the CLI's default decoding); ``by_original_validity`` gives
    all reconstruction shares again over the test designs that are geometrically valid
    themselves and over the rest.

    ``n_edit`` (default ``n_test``) and ``n_topology`` (default: the whole topology set,
    taken evenly over its shards) reduce the work when time is short; they are reported.
    ``best_of`` > 1 also measures valid-and-same-topology for ``GenomeModel.decode(...,
    best_of=K)`` on the first ``n_best_of`` test designs (K decodes each, so a subset).

    For a model with a topology head, ``details["topology_head"]`` gives the share of test
    designs whose plan is their topology, and the reconstruction measures on the first
    ``n_topology_head`` test designs decoded both ways: with the head's plan and by the
    decoder alone.

    ``details["decoded"]``: the measures on decoded bodies (:mod:`backend.genome._decoded`)
    on the first test designs, sized by ``decoded`` (default :class:`DecodedEvalConfig`).
    """
    say = log or (lambda msg: None)
    t_start = time.perf_counter()
    test = load_split(data_root, "test", limit=n_test)
    if len(test) < n_test:
        raise ValueError(f"the test set holds {len(test)} designs, fewer than --n-test {n_test}")
    designs = test.designs()
    timings = {}

    t = time.perf_counter()
    z = model.encode_set(test)
    timings["encode_s"] = time.perf_counter() - t
    say(f"encoded {len(z)} test designs")

    t = time.perf_counter()
    dec = _decoded(model, z, geometric=False)
    timings["decode_s"] = time.perf_counter() - t
    t = time.perf_counter()
    dec_geo = _decoded(model, z, geometric=True)
    timings["decode_geometric_s"] = time.perf_counter() - t
    rows = _reconstruction_rows(designs, dec, dec_geo)
    rec = _shares(rows)
    t = time.perf_counter()
    by_validity = _split_by_original_validity(designs, rows)
    timings["original_validity_s"] = time.perf_counter() - t
    say(
        f"reconstruction: appendages {rec['appendage_accuracy']:.3f}, joints {rec['joint_accuracy']:.3f}, "
        f"validity {rec['validity']:.3f}; with geometric masking: validity "
        f"{rec['validity_geometric_masking']:.3f}, valid and same topology "
        f"{rec['valid_same_topology_geometric_masking']:.3f} (of the "
        f"{by_validity['valid']['n']} valid test designs: "
        f"{by_validity['valid'].get('valid_same_topology_geometric_masking', float('nan')):.3f})"
    )

    head = None
    plan = model.topology_plan(z)
    if plan is not None:
        t = time.perf_counter()
        nf = min(n_topology_head, len(test))
        planned = [tuple(int(n) for n in row if n) for row in plan]
        planned_rows = _reconstruction_rows(
            designs[:nf],
            _decoded(model, z[:nf], geometric=False, plan_topology=True),
            _decoded(model, z[:nf], geometric=True, plan_topology=True),
        )
        plan_accuracy = float(np.mean([p == d.topology for p, d in zip(planned, designs, strict=True)]))
        planned_shares, alone_shares = _shares(planned_rows), _shares(rows, slice(nf))
        head = {
            "plan_accuracy": plan_accuracy,
            "n": nf,
            "planned": planned_shares,
            "decoder_alone": alone_shares,
        }
        timings["topology_head_s"] = time.perf_counter() - t
        say(
            f"topology head: plan right for {plan_accuracy:.3f}; first {nf}, same topology "
            f"planned {planned_shares['topology_accuracy_reconstruction']:.3f}, "
            f"decoder alone {alone_shares['topology_accuracy_reconstruction']:.3f}"
        )

    best = None
    if best_of > 1 and n_best_of > 0:
        t = time.perf_counter()
        nb = min(n_best_of, len(test))
        dec_best = model.decode(z[:nb], geometric_masking=True, best_of=best_of, seed=seed)
        ok = _geometric_valid(dec_best) & _same_topology(designs[:nb], dec_best)
        best = {
            "k": best_of,
            "n": nb,
            "valid_same_topology": float(np.mean(ok)),
            "greedy_on_same_designs": _shares(rows, slice(nb))["valid_same_topology_geometric_masking"],
        }
        timings["best_of_s"] = time.perf_counter() - t
        say(f"best of {best_of} (first {nb}): valid and same topology {best['valid_same_topology']:.3f}")

    z_aug = model.encode_set(test, augment_seed=seed + 1)
    r1 = recall_at_1(z, z_aug)
    say(f"recall@1 {r1:.3f}")

    t = time.perf_counter()
    n_edit = len(test) if n_edit is None else min(n_edit, len(test))
    rng = np.random.default_rng([seed, 7])
    edits = [remove_distal(designs[i], 4, rng) for i in range(n_edit)]
    flat = [e for es in edits for e in es]
    z_flat = model.encode(flat) if flat else np.zeros((0, z.shape[1]), np.float32)
    splits = np.cumsum([len(es) for es in edits])[:-1]
    rhos = edit_rho(z[:n_edit], np.split(z_flat, splits))
    timings["edit_s"] = time.perf_counter() - t
    rho_ok = rhos[np.isfinite(rhos)]
    say(f"edit rho {rho_ok.mean():.3f} ± {rho_ok.std():.3f} over {len(rho_ok)} designs")

    t = time.perf_counter()
    topo = load_split(data_root, "topology")
    if n_topology is not None and n_topology < len(topo):
        take = np.linspace(0, len(topo) - 1, n_topology).round().astype(np.int64)
        topo = topo.subset(take)
    zt = model.encode_set(topo)
    topo_designs = topo.designs()
    dec_t = [d.topology for d in _decoded(model, zt, geometric=False)]
    nn10 = knn(zt, 10)
    topo_nn = topology_knn_accuracy(nn10, [d.topology for d in topo_designs], dec_t)
    length_r = knn_pearson(nn10, topo.length_m)
    volume_r = knn_pearson(nn10, topo.volume_m3)
    timings["topology_s"] = time.perf_counter() - t
    say(f"10-NN: topology {topo_nn:.3f}, length r {length_r:.3f}, volume r {volume_r:.3f}")

    metrics = {
        "appendage_accuracy": rec["appendage_accuracy"],
        "joint_accuracy": rec["joint_accuracy"],
        "validity": rec["validity"],
        "validity_geometric_masking": rec["validity_geometric_masking"],
        "recall_at_1": r1,
        "edit_rho": float(rho_ok.mean()),
        "topology_10nn_accuracy": topo_nn,
        "length_10nn_r": length_r,
        "volume_10nn_r": volume_r,
    }
    t = time.perf_counter()
    dcfg = decoded or DecodedEvalConfig(n_designs=min(200, len(designs)), n_paths=min(20, len(designs) // 2))
    decoded_res = evaluate_decoded(model, designs, config=dcfg, log=say)
    timings["decoded_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t_start
    details = {
        "edit_rho_std": float(rho_ok.std()),
        "edit_rho_designs": int(len(rho_ok)),
        "topology_accuracy_reconstruction": rec["topology_accuracy_reconstruction"],
        "valid_same_topology_geometric_masking": rec["valid_same_topology_geometric_masking"],
        "by_original_validity": by_validity,
        "best_of": best,
        "topology_head": head,
        "decoded": decoded_res,
        "n_test": len(test),
        "n_edit": n_edit,
        "n_topology": len(topo),
        "timings_s": timings,
        "model": model.source,
    }
    return GenomeEval(metrics=metrics, details=details)


def format_table(metrics: dict, details: dict | None = None) -> str:
    """Markdown table: this model beside the paper's rows."""
    head = [
        "App. acc.",
        "Joint acc.",
        "Valid",
        "Valid (geom. mask)",
        "Recall@1",
        "Edit ρ",
        "Topo 10-NN",
        "Length r",
        "Volume r",
    ]
    lines = ["| Model | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for name, row in PAPER_ROWS.items():
        lines.append(f"| {name} | " + " | ".join("–" if v is None else f"{v:.2f}" for v in row) + " |")
    cells = [f"{metrics[k]:.2f}" for k in METRIC_KEYS]
    if details and "edit_rho_std" in details:
        cells[5] = f"{metrics['edit_rho']:.2f} ± {details['edit_rho_std']:.2f}"
    lines.append("| this model | " + " | ".join(cells) + " |")
    details = details or {}
    split = details.get("by_original_validity")
    if split:
        key = "valid_same_topology_geometric_masking"
        lines.append(
            f"\nValid and same topology (geom. mask): {details[key]:.2f} of all test designs; "
            + "; ".join(
                f"{split[g][key]:.2f} of the {split[g]['n']} {g} ones"
                for g in ("valid", "invalid")
                if split[g]["n"]
            )
            + "."
        )
    head_details = details.get("topology_head")
    if head_details:
        lines.append(
            f"\nTopology head: plan = true topology for {head_details['plan_accuracy']:.2f} of test designs. "
            f"First {head_details['n']} test designs:"
        )
        for name in ("planned", "decoder_alone"):
            r = head_details[name]
            lines.append(
                f"- {name.replace('_', ' ')}: app. {r['appendage_accuracy']:.2f}, "
                f"joint {r['joint_accuracy']:.2f}, "
                f"same topology {r['topology_accuracy_reconstruction']:.2f}, valid {r['validity']:.2f}, "
                f"valid and same topology (geom. mask) {r['valid_same_topology_geometric_masking']:.2f}"
            )
    return "\n".join(lines)
