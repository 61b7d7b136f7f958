"""Print the README summary of the experiments from their run JSONs (no number typed by hand).

Usage: python experiments/summary.py [--readme]   (--readme rewrites README.md between its markers)"""
import contextlib
import io
import json
import sys
from pathlib import Path

import numpy as np

PAPER_T2 = {("mgn", "scratch"): (0.062391, 0.064114, 0.070436), ("mgn", "first-n"): (0.056409, 0.057404, 0.058858),
            ("mgn", "uniform"): (0.054644, 0.055432, 0.060024), ("sgunet", "scratch"): (0.059615, 0.063806, 0.064714),
            ("sgunet", "first-n"): (0.057769, 0.059909, 0.061929),
            ("sgunet", "uniform"): (0.056966, 0.057517, 0.057560)}


def load(name):
    return [json.loads(p.read_text()) for p in sorted(Path("results", name, "runs").glob("*.json"))]


def cell(runs, model, method, fraction, tag=""):
    v = [r["scores"]["test"]["rmse_all"]["mean"] for r in runs
         if (r["model"], r["method"], r["fraction"], r.get("tag", "")) == (model, method, fraction, tag)]
    return np.array(v)


def main():
    pre = load("pretrain")
    for r in pre:
        s = r["scores"]
        print(f"pretrain {r['model']}: {r['steps']} steps, train RMSE {s['train']['rmse_all']['mean']:.4g}, "
              f"valid RMSE {s['valid']['rmse_all']['mean']:.4g} (paper 1M steps: SguNet 4.20e-4 / 4.27e-4, "
              f"MGN 8.32e-4 / 5.80e-4)")
    t2 = load("table2")
    print("\n| model | method | all (ours) | all (paper) | 1/8 (ours) | 1/8 (paper) | 1/16 (ours) | 1/16 (paper) |")
    print("|---|---|---|---|---|---|---|---|")
    for (model, method), paper in PAPER_T2.items():
        row = [f"| {model} | {method} "]
        for f, p in zip((1, 8, 16), paper):
            v = cell(t2, model, method, f)
            ours = f"{v.mean():.4g} ± {v.std(ddof=1) if len(v) > 1 else 0:.2g} (n={len(v)})" if len(v) else "not run"
            row.append(f"| {ours} | {p} ")
        print("".join(row) + "|")
    for model in ("sgunet", "mgn"):
        a, b = cell(t2, model, "scratch", 16), cell(t2, model, "uniform", 16)
        if len(a) and len(b):
            print(f"\n{model}: FT-Uniform vs scratch at 1/16: {100 * (a.mean() - b.mean()) / a.mean():+.2f}% "
                  f"(positive = fine-tuning better; paper SguNet: +11.05%)")
    ab = load("ablations")
    if ab:
        on, off = cell(ab, "sgunet", "uniform", 16, "l2sp"), cell(t2, "sgunet", "uniform", 16)
        print(f"\nL2-SP (lambda 1e-3) on: {on.mean():.4g} (n={len(on)}) vs off: "
              f"{off.mean() if len(off) else float('nan'):.4g} (n={len(off)}), SguNet FT-Uniform at 1/16")


def update_readme():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main()
    readme = Path("README.md")
    text = readme.read_text()
    start, end = "<!-- experiments:start -->", "<!-- experiments:end -->"
    head, rest = text.split(start)
    _, tail = rest.split(end)
    block = (f"{start}\nOutput of `python experiments/summary.py` (test rollout RMSE from the best-validation "
             f"checkpoint, mean ± std over seeds; paper values beside ours — different data and units, so only the "
             f"orderings compare):\n\n{buf.getvalue().strip()}\n{end}")
    readme.write_text(head + block + tail)


if __name__ == "__main__":
    update_readme() if "--readme" in sys.argv else main()
