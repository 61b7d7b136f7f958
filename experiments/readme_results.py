"""The README's short results summary, made from committed result files (never typed): the shipped
models on fresh data, the demo, the 2D accuracy study's 30-minute recipe and the transfer tables
(SguNet and MGN at the smallest data fraction of each).

Usage: python experiments/readme_results.py   (rewrites README.md between its results markers)"""
import json
from pathlib import Path

import numpy as np
from scipy import stats

from docblock import replace_block
import summary
from sgunet.simulate.metrics import shown


def shipped() -> list[str]:
    lines = []
    for path in sorted(Path("results/shipped").glob("*.json")):
        r = json.loads(path.read_text())
        s = r["fresh"]["summary"]
        lines.append(f"- `{r['name']}` on {r['fresh']['num_trajectories']} freshly generated trajectories: rollout RMSE "
                     f"{s['rmse_all']['mean']:.4g}, {shown(s['rmse_vs_rest']['mean'])}× the rest predictor, "
                     f"{shown(s['rmse_vs_follow']['mean'])}× rigid follow, strain error "
                     f"{shown(s['strain_vs_true']['mean'])}× the true strains "
                     f"([card](src/sgunet/pretrained/{r['name']}.md)).")
    return lines


def demo() -> list[str]:
    path = Path("results/demo/results.json")
    if not path.exists():
        return []
    r = json.loads(path.read_text())
    ev = r["evaluation"]
    if "fine-tuned" not in ev:
        return []
    ft, sc = ev["fine-tuned"]["summary"], ev["scratch"]["summary"]
    return [f"- Demo ({r['steps']} steps each, {r['generation']['written']} fresh 2D plates): fine-tuned from "
            f"`abcd-mini` {ft['rmse_all']['mean']:.4g} ({shown(ft['rmse_vs_rest']['mean'])}× rest), from scratch "
            f"{sc['rmse_all']['mean']:.4g} ({shown(sc['rmse_vs_rest']['mean'])}× rest) "
            "([report](results/demo/report.md); one seed, a demonstration)."]


def accuracy() -> list[str]:
    runs = [json.loads(p.read_text()) for p in sorted(Path("results/accuracy").glob("pool8n1e3_30min*.json"))]
    if not runs:
        return []
    ratios = np.array([r["test"]["rmse_vs_rest"]["mean"] for r in runs])
    return [f"- 2D plate, `sgunet_deformable_plate_pool8` trained 30 minutes on one core ({len(runs)} seeds, "
            f"{runs[0]['train_trajectories']} plates): {ratios.mean():.3f} ± {ratios.std(ddof=1):.3f}× the rest "
            "predictor on 20 test plates ([study](docs/accuracy.md))."]


MODEL_NAMES = {"sgunet": "SguNet", "mgn": "MGN"}


def transfer(table: str, fraction: int, data: str, model: str) -> list[str]:
    """``model`` fine-tuned against from scratch at 1/``fraction`` of ``data``, from ``results/TABLE``."""
    runs = summary.load(table)
    scratch = summary.cell(runs, model, "scratch", fraction)
    gains = []
    for method, name in (("uniform", "Uniform"), ("first-n", "First-N")):
        ft = summary.cell(runs, model, method, fraction)
        if min(len(scratch), len(ft)) < 2:
            continue
        p = stats.ttest_ind(scratch, ft, equal_var=False).pvalue
        gains.append(f"fine-tuned ({name}) {ft.mean():.4g} ({summary.gain(scratch.mean(), ft.mean()):+.1f}%, "
                     f"Welch p = {p:.2f}, {len(ft)} seeds)")
    if not gains:
        return []
    steps = " / ".join(f"{n:,}" for n in sorted({r["steps"] for r in runs}))
    return [f"- Transfer ({steps} steps per run): {MODEL_NAMES[model]} at 1/{fraction} of {data}, from scratch {scratch.mean():.4g} "
            f"({len(scratch)} seeds) vs " + ", ".join(gains) + " ([experiments](docs/experiments.md))."]


def main() -> None:
    lines = shipped() + demo() + accuracy()
    for table, fraction, data in (("table2", 16, "the 2D plates"), ("table3", 8, "the 3D plates")):
        lines += [line for model in MODEL_NAMES for line in transfer(table, fraction, data, model)]
    replace_block("README.md", "results", lines)


if __name__ == "__main__":
    main()
