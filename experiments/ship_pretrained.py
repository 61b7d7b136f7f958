"""Write the shipped pre-trained checkpoint (model + normalisers + config, no optimizer state) and
its model card from a finished pre-training run.

Usage: python experiments/ship_pretrained.py [RUN_JSON] [NAME]
  defaults: results/pretrain/runs/sgunet_scratch_f1_s0.json, abcd-mini
"""
import json
import sys
from pathlib import Path

from sgunet.models import build_model, parameter_count
from sgunet.simulate.checkpoint import load_checkpoint, save_checkpoint
from sgunet.simulate.shipped import PRETRAINED_DIR


def main():
    run_json = Path(sys.argv[1] if len(sys.argv) > 1 else "results/pretrain/runs/sgunet_scratch_f1_s0.json")
    name = sys.argv[2] if len(sys.argv) > 2 else "abcd-mini"
    result = json.loads(run_json.read_text())
    ckpt_path = Path("runs/pretrain") / result["id"] / "best.pt"
    state = load_checkpoint(ckpt_path)
    PRETRAINED_DIR.mkdir(parents=True, exist_ok=True)
    out = PRETRAINED_DIR / f"{name}.pt"
    save_checkpoint(out, {"config": state["config"], "model": state["model"], "step": state["step"],
                          "best_valid": state["best_valid"], "history": state["history"]})
    cfg = state["config"]
    scores = result["scores"]
    card = [f"# Pre-trained checkpoint `{name}`", "",
            f"Written by `python experiments/ship_pretrained.py {run_json}` from `{ckpt_path}` "
            f"(best validation step {state['step']}).", "",
            f"- model: {cfg['model']['type']} ({cfg.get('name')}), {parameter_count(build_model(cfg['model'])):,} parameters, "
            f"latent {cfg['model']['latent']}, config `{json.dumps(cfg['model'])}`",
            f"- data: {result['data']} — ABCD-mini, {result['train_trajectories']} training trajectories "
            "(see results/pretrain/table.md and experiments/pretrain.yaml)",
            f"- training: {result['steps']} steps, seed {result['seed']}, batch {cfg['train']['batch_size']}, "
            f"lr {cfg['train']['lr']} -> {cfg['train']['lr_final']}",
            f"- rollout RMSE (20 steps, all steps): validation {scores['valid']['rmse_all']['mean']:.4g} ± "
            f"{scores['valid']['rmse_all']['std']:.2g} (n={scores['valid']['rmse_all']['n']}), train "
            f"{scores['train']['rmse_all']['mean']:.4g} ± {scores['train']['rmse_all']['std']:.2g} "
            f"(n={scores['train']['rmse_all']['n']})",
            f"- file size: {out.stat().st_size / 1e6:.1f} MB", "",
            f"Use: `sgunet finetune CONFIG --pretrained {name} --mapping uniform --data DIR --out RUN`.", ""]
    (PRETRAINED_DIR / f"{name}.md").write_text("\n".join(card))
    print(out, out.stat().st_size)


if __name__ == "__main__":
    main()
