"""Record a 2-hour training on all 3D training plates as a candidate for the shipped ``plate3d``:
its run summary (validation curve, steps, wall time) and command, plus the scores on the model
card's fresh plates when it is the shipped model (``results/shipped/plate3d.json`` with the same
training command). Writes ``results/plate3d_recipes/candidates/NAME.json``, which
``experiments/plate3d_report.py`` turns into the candidate lines of docs/accuracy.md.

Usage: python experiments/record_candidate.py NAME RUN_FOLDER --tag RECIPE_ROW --train-command "..." """
import argparse
import json
from pathlib import Path

from plate3d_report import OUT, SHIPPED


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("name")
    p.add_argument("run", type=Path, help="finished run folder (summary.json)")
    p.add_argument("--tag", required=True, help="the row of experiments/plate3d_recipes.yaml whose recipe it trained")
    p.add_argument("--train-command", required=True)
    args = p.parse_args()
    summary_path = args.run / "summary.json"
    if not summary_path.is_file():
        raise SystemExit(f"{summary_path}: missing (is {args.run} a finished run folder?)")
    record = {"name": args.name, "tag": args.tag, "train_command": args.train_command,
              "summary": json.loads(summary_path.read_text())}
    shipped = json.loads(SHIPPED.read_text()) if SHIPPED.exists() else {}
    if shipped.get("train_command") == args.train_command:
        record["fresh"] = {k: shipped["fresh"][k] for k in ("command", "split", "num_trajectories", "summary")}
    candidates = OUT / "candidates"
    candidates.mkdir(parents=True, exist_ok=True)
    (candidates / f"{args.name}.json").write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
