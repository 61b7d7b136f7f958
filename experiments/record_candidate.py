"""Record a 2-hour training on all 3D training plates as a candidate for the shipped ``plate3d``:
its run summary (validation curve, steps, wall time) and command, plus the scores on the model
card's fresh plates when it is the shipped model (``results/shipped/plate3d.json`` with the same
training command). Writes ``results/plate3d_recipes/candidates/NAME.json``, which
``experiments/plate3d_report.py`` turns into the candidate lines of docs/accuracy.md.

Usage: python experiments/record_candidate.py NAME RUN_FOLDER --tag RECIPE_ROW --train-command "..."
       python experiments/record_candidate.py NAME --valid-scores SCORES.json --valid-command "..."
           (adds to a recorded one)
  --valid-scores: ``sgunet evaluate MODEL --data DATA --split valid --json`` of the candidate's best
                  checkpoint on all validation plates (its summary is kept, with --valid-command). """
import argparse
import json
from pathlib import Path

from plate3d_report import OUT, SHIPPED


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("name")
    p.add_argument("run", type=Path, nargs="?", help="finished run folder (summary.json); omitted: add to NAME's record")
    p.add_argument("--tag", help="the row of experiments/plate3d_recipes.yaml whose recipe it trained")
    p.add_argument("--train-command")
    p.add_argument("--valid-scores", type=Path, help="sgunet evaluate --split valid --json of its best checkpoint")
    p.add_argument("--valid-command", help="the command that wrote --valid-scores")
    args = p.parse_args()
    path = OUT / "candidates" / f"{args.name}.json"
    if args.run is None:
        if not path.is_file() or args.valid_scores is None:
            raise SystemExit(f"{path}: no such record (without RUN_FOLDER, --valid-scores adds to a recorded candidate)")
        record = json.loads(path.read_text())
    else:
        summary_path = args.run / "summary.json"
        if not summary_path.is_file():
            raise SystemExit(f"{summary_path}: missing (is {args.run} a finished run folder?)")
        if not (args.tag and args.train_command):
            raise SystemExit("--tag and --train-command are needed with a run folder")
        record = {"name": args.name, "tag": args.tag, "train_command": args.train_command,
                  "summary": json.loads(summary_path.read_text())}
        shipped = json.loads(SHIPPED.read_text()) if SHIPPED.exists() else {}
        if shipped.get("train_command") == args.train_command:
            record["fresh"] = {k: shipped["fresh"][k] for k in ("command", "split", "num_trajectories", "summary")}
    if args.valid_scores is not None:
        if not args.valid_command:
            raise SystemExit("--valid-command is needed with --valid-scores")
        scores = json.loads(args.valid_scores.read_text())
        if scores.get("split") != "valid":
            raise SystemExit(f"{args.valid_scores}: split '{scores.get('split')}', not the validation split")
        record["valid"] = {"command": args.valid_command, **{k: scores[k] for k in ("num_trajectories", "summary")}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
