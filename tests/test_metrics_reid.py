"""CMC and mAP (torchreid ``eval_market1501`` protocol) on hand-computed rankings, and a
cross-check against a transcription of torchreid's loop on random data."""

from __future__ import annotations

import numpy as np
import pytest

from hil.metrics.reid import average_precision, cmc_curve, rank_queries


def test_rank_queries_by_hand() -> None:
    # q1: relevant at ranks 2 and 4 -> rank-1 miss, AP = (1/2 + 2/4) / 2 = 0.5
    # q2: relevant at rank 1 of a 1-entry gallery -> hit everywhere, AP 1
    # q3: nothing relevant -> skipped
    result = rank_queries(
        [np.array([0, 1, 0, 1], bool), np.array([1], bool), np.array([0, 0], bool)]
    )
    assert result.cmc == {"1": 0.5, "5": 1.0, "10": 1.0, "20": 1.0}
    assert result.mean_ap == pytest.approx(0.75)
    assert (result.queries, result.skipped) == (2, 1)


def test_cmc_curve_and_ap() -> None:
    assert cmc_curve(np.array([0, 0, 1, 0], bool), 5).tolist() == [0, 0, 1, 1, 1]
    assert average_precision(np.array([1, 0, 1, 0, 0, 1], bool)) == pytest.approx(
        (1 / 1 + 2 / 3 + 3 / 6) / 3
    )
    assert average_precision(np.zeros(3, bool)) == 0.0


def test_no_valid_query() -> None:
    result = rank_queries([np.zeros(4, bool)])
    assert (
        result.queries == 0
        and result.skipped == 1
        and result.mean_ap is None
        and result.cmc is None
    )


def torchreid_eval(
    distmat: np.ndarray, q_pids: np.ndarray, g_pids: np.ndarray, max_rank: int
) -> tuple[np.ndarray, float]:
    """torchreid's eval_market1501 loop, with no camera filtering (all camids differ)."""
    indices = np.argsort(distmat, axis=1)
    matches = (g_pids[indices] == q_pids[:, np.newaxis]).astype(np.int32)
    all_cmc, all_ap = [], []
    for q_idx in range(distmat.shape[0]):
        raw_cmc = matches[q_idx]
        if not np.any(raw_cmc):
            continue
        cmc = raw_cmc.cumsum()
        cmc[cmc > 1] = 1
        all_cmc.append(cmc[:max_rank])
        tmp = raw_cmc.cumsum() / (np.arange(raw_cmc.size) + 1.0) * raw_cmc
        all_ap.append(tmp.sum() / raw_cmc.sum())
    return np.asarray(all_cmc, dtype=np.float64).mean(axis=0), float(np.mean(all_ap))


def test_agrees_with_torchreid_loop() -> None:
    rng = np.random.default_rng(0)
    distmat = rng.random((40, 30))
    q_pids, g_pids = rng.integers(0, 12, 40), rng.integers(0, 12, 30)
    cmc, mean_ap = torchreid_eval(distmat, q_pids, g_pids, 20)
    ranked = [g_pids[np.argsort(distmat[q])] == q_pids[q] for q in range(40)]
    result = rank_queries(ranked)
    assert result.mean_ap == pytest.approx(mean_ap)
    assert [result.cmc[k] for k in ("1", "5", "10", "20")] == pytest.approx(
        [cmc[0], cmc[4], cmc[9], cmc[19]]
    )
