"""Crop-to-crop retrieval of the visual embedders: CMC and mAP, cross-camera.

Protocol: within each world (seed), every crop is a query and the gallery is every crop of that
world seen by *another* robot (as Market-1501 leaves out same-camera gallery entries, so a
near-duplicate from the next frame does not count as re-identification). Gallery entries are
ranked by cosine distance; relevance is the same person. CMC and mAP are
:func:`hil.metrics.reid.rank_queries` (torchreid's ``eval_market1501``); queries whose person
no other robot saw are skipped and counted.

Run: ``python -m hil.baseline.evaluate --model robot_runtime/models/reid_int8.onnx
.cache/baseline/test.npz .cache/baseline/eval-six-people.npz``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hil.baseline.dataset import CropSet
from hil.metrics.reid import RankingResult, order_by_distance, rank_queries
from robot_runtime.perception.visual import ColorHistogramEmbedder, CropEmbedder, OnnxReidEmbedder


def ranked_relevance(embeddings: np.ndarray, people: np.ndarray, robots: np.ndarray
                     ) -> list[np.ndarray]:
    """Per query crop, the cross-robot gallery's relevance in ranked order.

    Args:
        embeddings: ``(N, D)`` unit rows of one world's crops.
        people: ``(N,)`` person ids; robots: ``(N,)`` robot that saw each crop.
    """
    distances = 1.0 - embeddings @ embeddings.T
    ranked = []
    for query in range(len(people)):
        gallery = np.flatnonzero(robots != robots[query])
        order = gallery[order_by_distance(distances[query, gallery])]
        ranked.append(people[order] == people[query])
    return ranked


def evaluate(embedder: CropEmbedder, crops: CropSet) -> RankingResult:
    """Cross-robot crop retrieval over all worlds of ``crops`` (queries pooled)."""
    embeddings = embedder.embed(list(crops.images))
    ranked: list[np.ndarray] = []
    for seed in np.unique(crops.seeds):
        rows = np.flatnonzero(crops.seeds == seed)
        ranked += ranked_relevance(embeddings[rows], crops.person_ids[rows], crops.robots[rows])
    return rank_queries(ranked)


def evaluate_sets(model: Path | None, paths: list[Path]) -> dict[str, dict[str, object]]:
    """``{set name: {embedder: figures}}`` for the re-id model and the colour histogram."""
    embedders: dict[str, CropEmbedder] = {"reid": OnnxReidEmbedder(model),
                                         "histogram": ColorHistogramEmbedder()}
    table: dict[str, dict[str, object]] = {}
    for path in paths:
        crops = CropSet.load(path)
        table[path.stem] = {"crops": len(crops),
                            "identities": int(np.unique(crops.identities).size)}
        for name, embedder in embedders.items():
            result = evaluate(embedder, crops)
            table[path.stem][name] = {"rank1": round(result.cmc["1"], 4),
                                      "rank5": round(result.cmc["5"], 4),
                                      "map": round(result.mean_ap, 4),
                                      "queries": result.queries, "skipped": result.skipped}
    return table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sets", type=Path, nargs="+", help="crop sets (.npz)")
    parser.add_argument("--model", type=Path, default=None, help="re-id ONNX (default: packaged)")
    args = parser.parse_args(argv)
    print(json.dumps(evaluate_sets(args.model, args.sets), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
