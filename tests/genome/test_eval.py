"""The evaluation's typed result."""

from __future__ import annotations

import pytest

from backend.genome._eval import METRIC_KEYS, GenomeEval


def test_result_holds_the_nine_metrics_in_order_and_is_read_only():
    metrics = {k: i / 10 for i, k in enumerate(METRIC_KEYS)}
    res = GenomeEval(metrics=metrics, details={"n_test": 12})
    assert tuple(res.metrics) == METRIC_KEYS
    assert res.to_dict() == {"metrics": metrics, "details": {"n_test": 12}}
    with pytest.raises(TypeError):
        res.metrics["recall_at_1"] = 1.0  # type: ignore[index]
    metrics["recall_at_1"] = 0.5  # the caller's dict is copied, not shared
    assert res.metrics["recall_at_1"] == 0.4
    with pytest.raises(ValueError, match="must have the keys"):
        GenomeEval(metrics=dict(reversed(list(metrics.items()))), details={})
