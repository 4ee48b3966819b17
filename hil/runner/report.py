"""The run's human outputs: a terminal summary and a self-contained ``report.html``.

The report holds a table of every figure per scenario and method, CMC curves, purity bars, and
for each of the paper's three queries a row of the images each robot returned with its cluster
summary (images and plots embedded as data URIs, so the file travels alone).
"""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

FIGURES = ("cmc1", "cmc5", "map", "purity", "normalized_purity", "clusters", "people_found",
           "fragmentation", "query_rank1", "query_map", "bytes_sent", "bytes_received")


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    cmc = row.get("cmc") or {}
    return {**row, "cmc1": cmc.get("1"), "cmc5": cmc.get("5")}


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def summary_table(metrics: dict[str, Any]) -> str:
    header = ["robot", *FIGURES]
    rows = [[r["robot"], *(_fmt(_flat(r).get(k)) for k in FIGURES)] for r in metrics["robots"]]
    rows.append(["swarm", *(_fmt(_flat(metrics["swarm"]).get(k)) for k in FIGURES)])
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)


def print_summary(metrics: dict[str, Any], out: Path) -> None:
    print(f"\n{metrics['scenario']} / {metrics['method']} / seed {metrics['seed']}: "
          f"{metrics['sim_seconds']:.0f} s simulated in {metrics['wall_seconds']:.0f} s "
          f"(real-time factor {metrics['realtime_factor']:.2f}), peak RSS total "
          f"{metrics.get('peak_rss_total_bytes', 0) / 2**20:.0f} MiB\n")
    print(summary_table(metrics))
    queries = json.loads((out / "queries.json").read_text()) if (out / "queries.json").exists() else {}
    if queries:
        print("\nThe paper's queries (each robot's best answer):")
        texts = [q["query"] for q in next(iter(queries.values()))]
        for number, text in enumerate(texts):
            print(f'  "{text}"')
            for robot, answers in queries.items():
                answer = answers[number]["answer"]
                if answer is None:
                    print(f"    {robot}: no cluster")
                else:
                    print(f"    {robot}: {answer['score']:.2f}  {answer['summary']}"
                          f"  ({answer['members']} obs)")
    print(f"\nreport: {out / 'report.html'}")


def _png(figure: Any) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    plt.close(figure)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()


def _label(metrics: dict[str, Any]) -> str:
    return f"{metrics['scenario']} / {metrics['method']} / seed {metrics['seed']}"


def cmc_plot(runs: Sequence[dict[str, Any]]) -> str:
    figure, axis = plt.subplots(figsize=(5, 3.2))
    for metrics in runs:
        cmc = metrics["swarm"].get("cmc") or {}
        ranks = sorted(int(r) for r in cmc)
        axis.plot(ranks, [cmc[str(r)] for r in ranks], marker="o", label=_label(metrics))
    axis.set_xlabel("rank")
    axis.set_ylabel("CMC (swarm mean)")
    axis.set_ylim(0, 1.02)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    return _png(figure)


def purity_plot(runs: Sequence[dict[str, Any]]) -> str:
    figure, axis = plt.subplots(figsize=(5, 3.2))
    labels = [_label(m) for m in runs]
    positions = range(len(runs))
    axis.bar([p - 0.2 for p in positions], [m["swarm"].get("purity") or 0 for m in runs], 0.4,
             label="purity")
    axis.bar([p + 0.2 for p in positions], [m["swarm"].get("normalized_purity") or 0 for m in runs],
             0.4, label="normalized purity")
    axis.set_xticks(list(positions), labels, rotation=20, ha="right", fontsize=7)
    axis.set_ylim(0, 1.02)
    axis.legend(fontsize=7)
    return _png(figure)


def _image_uri(path: Path) -> str | None:
    if not path.exists():
        return None
    return "data:image/jpeg;base64," + base64.b64encode(path.read_bytes()).decode()


def _queries_html(run_dir: Path) -> str:
    path = run_dir / "queries.json"
    if not path.exists():
        return ""
    queries = json.loads(path.read_text())
    if not queries:
        return ""
    texts = [q["query"] for q in next(iter(queries.values()))]
    parts = []
    for number, text in enumerate(texts):
        cells = []
        for robot, answers in queries.items():
            answer = answers[number]["answer"]
            uri = _image_uri(run_dir / "queries" / answer["image"]) if answer and answer.get("image") else None
            image = f'<img src="{uri}" alt="{html.escape(robot)}">' if uri else '<div class="none">no image</div>'
            caption = html.escape(answer["summary"]) if answer else "no cluster"
            score = f"{answer['score']:.2f}" if answer else ""
            cells.append(f'<figure>{image}<figcaption><b>{html.escape(robot)}</b> {score}<br>'
                         f"{caption}</figcaption></figure>")
        parts.append(f'<h3>&ldquo;{html.escape(text)}&rdquo;</h3><div class="row">{"".join(cells)}</div>')
    return "".join(parts)


def write_report(out: Path, runs: Sequence[dict[str, Any]], run_dirs: Sequence[Path] | None = None) -> Path:
    """Write ``out/report.html`` for one or more runs' ``metrics.json`` contents."""
    run_dirs = list(run_dirs) if run_dirs is not None else [out] * len(runs)
    header = "".join(f"<th>{html.escape(k)}</th>" for k in ("scenario", "method", "seed", "robot", *FIGURES))
    rows = []
    for metrics in runs:
        for row in [*metrics["robots"], {"robot": "swarm", **metrics["swarm"]}]:
            flat = _flat(row)
            cells = [metrics["scenario"], metrics["method"], metrics["seed"], row["robot"],
                     *(flat.get(k) for k in FIGURES)]
            style = ' class="swarm"' if row["robot"] == "swarm" else ""
            rows.append(f"<tr{style}>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in cells) + "</tr>")
    queries = "".join(f"<h2>Queries: {html.escape(_label(m))}</h2>{_queries_html(d)}"
                      for m, d in zip(runs, run_dirs, strict=True))
    timing = "".join(f"<li>{html.escape(_label(m))}: {m['sim_seconds']:.0f} s simulated in "
                     f"{m['wall_seconds']:.0f} s, real-time factor {m['realtime_factor']:.2f}</li>"
                     for m in runs)
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>TD-SP HIL report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; font-size: 12px; }}
td, th {{ border: 1px solid #ccc; padding: 3px 6px; text-align: right; }}
tr.swarm td {{ font-weight: bold; background: #f3f3f3; }}
.row {{ display: flex; gap: 12px; flex-wrap: wrap; }}
figure {{ margin: 0; width: 160px; font-size: 11px; }}
figure img {{ max-height: 160px; max-width: 160px; border: 1px solid #999; }}
.none {{ width: 80px; height: 120px; background: #eee; color: #888; }}
</style></head><body>
<h1>TD-SP hardware-in-the-loop report</h1>
<ul>{timing}</ul>
<h2>Figures</h2>
<table><tr>{header}</tr>{"".join(rows)}</table>
<h2>CMC and purity</h2>
<img src="{cmc_plot(runs)}" alt="CMC curves"> <img src="{purity_plot(runs)}" alt="purity bars">
{queries}
<p>Metrics as defined in docs/metrics.md.</p>
</body></html>"""
    path = out / "report.html"
    path.write_text(page)
    return path
