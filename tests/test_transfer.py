import math

import numpy as np
import pytest
import torch

from helpers import small_cfg
from sgunet.models import build_model
from sgunet.transfer.mapping import TransferError, first_n_map, transfer_weights, uniform_map
from sgunet.transfer.regularization import L2SP


def test_hand_worked_maps():
    assert uniform_map(5, 2) == [[0, 1, 2], [3, 4]]
    assert uniform_map(2, 5) == [[0], [0], [0], [1], [1]]
    assert uniform_map(3, 3) == [[0], [1], [2]]
    assert uniform_map(7, 3) == [[0, 1, 2], [3, 4], [5, 6]]
    assert uniform_map(6, 3) == [[0, 1], [2, 3], [4, 5]]
    assert uniform_map(3, 7) == [[0], [0], [0], [1], [1], [1], [2]]
    assert uniform_map(1, 4) == [[0]] * 4 and uniform_map(4, 1) == [[0, 1, 2, 3]]
    assert first_n_map(2, 4) == [0, 1, None, None] and first_n_map(4, 2) == [0, 1]


@pytest.mark.parametrize("n_pt", range(1, 9))
@pytest.mark.parametrize("n_ft", range(1, 9))
def test_maps_have_the_shape_the_paper_describes(n_pt, n_ft):
    """Properties of section 3.4's rules, not the formulas again: one entry per fine-tuned block;
    growing repeats blocks in order; shrinking averages consecutive groups that cover every block,
    larger groups first; First-N copies the shared prefix."""
    m = uniform_map(n_pt, n_ft)
    assert len(m) == n_ft and all(len(g) >= 1 and all(0 <= j < n_pt for j in g) for g in m)
    if n_pt <= n_ft:
        firsts = [g[0] for g in m]
        assert all(len(g) == 1 for g in m) and firsts[0] == 0 and firsts == sorted(firsts)
        assert max(firsts.count(j) for j in set(firsts)) == math.ceil(n_ft / n_pt)
    else:
        assert [j for g in m for j in g] == list(range(n_pt))
        sizes = [len(g) for g in m]
        assert max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)
    shared = min(n_pt, n_ft)
    assert first_n_map(n_pt, n_ft)[:shared] == list(range(shared))
    assert all(j is None for j in first_n_map(n_pt, n_ft)[shared:])


def _blocks(state, prefix):
    return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}


def test_uniform_transfer_tensors_are_the_expected_means():
    torch.manual_seed(0)
    pt_cfg = small_cfg("sgunet", dim=3, encoder_steps=3, gunet_steps=2, ratios=[4, 2, 2])
    pt = build_model(pt_cfg)
    ft = build_model(small_cfg("sgunet", dim=2, encoder_steps=2, gunet_steps=3, ratios=[2]))
    before = {k: v.clone() for k, v in ft.state_dict().items()}
    report = transfer_weights(pt.state_dict(), pt_cfg, ft, "uniform")
    s, f = pt.state_dict(), ft.state_dict()
    key = "edge_mlp.linears.1.weight"
    # encoder processors: 3 pt blocks -> 2 ft blocks: [0, 1] and [2]
    for name in ("mesh_processor", "elem_processor", "mesh_to_elem"):
        p = f"encoder.{name}.blocks."
        torch.testing.assert_close(f[f"{p}0.{key}"], (s[f"{p}0.{key}"] + s[f"{p}1.{key}"]) / 2)
        torch.testing.assert_close(f[f"{p}1.{key}"], s[f"{p}2.{key}"])
    # GUnet: 3 pt stages -> 1 ft stage (mean of all three), then 2 pt blocks -> 3 ft blocks [0, 0, 1]
    for side in ("down_processors", "up_processors"):
        for j, b in enumerate([0, 0, 1]):
            expected = torch.stack([s[f"gunet.{side}.{st}.blocks.{b}.{key}"] for st in range(3)]).mean(0)
            torch.testing.assert_close(f[f"gunet.{side}.0.blocks.{j}.{key}"], expected)
    torch.testing.assert_close(f[f"gunet.bottom.blocks.2.{key}"], s[f"gunet.bottom.blocks.1.{key}"])
    # encoder input MLPs and decoder stay at their initialisation
    for name in ("encoder.mesh_mlp.linears.0.weight", "decoder.mesh_mlp.linears.2.bias"):
        assert torch.equal(f[name], before[name]) and report[name]["init"] == "random"
    assert report[f"gunet.down_processors.0.blocks.0.{key}"]["init"] == "mean"
    assert len(report[f"gunet.down_processors.0.blocks.0.{key}"]["sources"]) == 3


def test_first_n_leaves_the_rest_at_initialisation():
    torch.manual_seed(1)
    pt_cfg = small_cfg("sgunet", encoder_steps=1, gunet_steps=1, ratios=[2])
    pt = build_model(pt_cfg)
    ft = build_model(small_cfg("sgunet", encoder_steps=2, gunet_steps=2, ratios=[2, 2]))
    before = {k: v.clone() for k, v in ft.state_dict().items()}
    transfer_weights(pt.state_dict(), pt_cfg, ft, "first-n")
    s, f = pt.state_dict(), ft.state_dict()
    key = "node_mlp.linears.0.weight"
    assert torch.equal(f[f"encoder.elem_processor.blocks.0.{key}"], s[f"encoder.elem_processor.blocks.0.{key}"])
    assert torch.equal(f[f"encoder.elem_processor.blocks.1.{key}"], before[f"encoder.elem_processor.blocks.1.{key}"])
    assert torch.equal(f[f"gunet.down_processors.0.blocks.0.{key}"], s[f"gunet.down_processors.0.blocks.0.{key}"])
    assert torch.equal(f[f"gunet.down_processors.0.blocks.1.{key}"], before[f"gunet.down_processors.0.blocks.1.{key}"])
    for k in f:
        if k.startswith("gunet.down_processors.1.") or k.startswith("gunet.up_processors.1."):
            assert torch.equal(f[k], before[k]), k  # stage 2 has no pre-trained counterpart


def test_mgn_to_mgn_and_keep_io():
    pt_cfg = small_cfg("mgn", processor_steps=5)
    pt = build_model(pt_cfg)
    ft = build_model(small_cfg("mgn", processor_steps=2))
    report = transfer_weights(pt.state_dict(), pt_cfg, ft, "uniform", keep_io=True)
    assert report["processor.blocks.0.edge_mlp.linears.0.weight"]["sources"][0].startswith("processor.blocks.0.")
    assert report["encoder.mesh_mlp.linears.0.weight"]["init"] == "copy"


def test_l2sp_zero_at_init_and_gradient():
    torch.manual_seed(0)
    model = build_model(small_cfg("mgn"))
    names = [n for n, _ in model.named_parameters() if "processor" in n]
    reg = L2SP(model, names, strength=0.3)
    assert float(reg(model).detach()) == 0.0
    assert not any(b.requires_grad for b in reg.buffers())
    with torch.no_grad():
        for n, p in model.named_parameters():
            p.add_(0.01 * torch.randn_like(p))
    model.zero_grad()
    reg(model).backward()
    params = dict(model.named_parameters())
    refs = dict(zip(reg.names, reg.buffers()))
    for n in names:
        torch.testing.assert_close(params[n].grad, 2 * 0.3 * (params[n].detach() - refs[n]))
    assert params["decoder.mesh_mlp.linears.0.weight"].grad is None


def test_bad_transfers_are_named():
    pt_cfg = small_cfg("sgunet")
    pt = build_model(pt_cfg)
    with pytest.raises(TransferError, match="latent sizes differ"):
        transfer_weights(pt.state_dict(), pt_cfg, build_model(small_cfg("sgunet", latent=32)))
    with pytest.raises(TransferError, match="unknown mapping 'random'"):
        transfer_weights(pt.state_dict(), pt_cfg, build_model(small_cfg("sgunet")), "random")
    with pytest.raises(TransferError, match="not a SguNet/MGN"):
        transfer_weights({}, {"type": "resnet"}, build_model(small_cfg("sgunet")))
    with pytest.raises(TransferError, match="cannot map a pre-trained sgunet onto a mgn"):
        transfer_weights(pt.state_dict(), pt_cfg, build_model(small_cfg("mgn")))


def test_finetune_from_checkpoint_runs_and_improves(plate_data, tmp_path):
    from sgunet.config import load_config
    from sgunet.train.finetune import make_prepare
    from sgunet.train.loop import train

    over = ["model.latent=16", "train.batch_size=4", "train.valid_every=10", "train.valid_trajectories=1",
            "train.lr=1e-3", "train.lr_final=1e-4", "train.log_every=5"]
    pre = load_config("sgunet_deformable_plate", over + ["model.encoder_steps=1", "model.gunet_steps=1"])
    train(pre, plate_data, tmp_path / "pre", steps=10, progress=False)
    ft = load_config("sgunet_deformable_plate", over)
    summary = train(ft, plate_data, tmp_path / "ft", steps=30, seed=1,
                    prepare=make_prepare(str(tmp_path / "pre" / "last.pt"), "uniform", l2sp=1e-4), progress=False)
    assert summary["transfer"]["mapping"] == "uniform"
    inits = {r["init"] for r in summary["transfer"]["tensors"].values()}
    assert inits == {"copy", "random"}
    import csv

    losses = [float(r["loss"]) for r in csv.DictReader(open(tmp_path / "ft" / "log.csv")) if r["loss"]]
    assert len(losses) == 6 and np.mean(losses[-2:]) < np.mean(losses[:2])


def test_shipped_abcd_mini_checkpoint_transfers_to_the_2d_plate():
    from sgunet.config import load_config
    from sgunet.simulate.shipped import resolve_checkpoint as resolve_pretrained
    from sgunet.train.finetune import make_prepare
    from sgunet.simulate.simulator import LearnedSimulator

    path = resolve_pretrained("abcd-mini")
    assert path.stat().st_size < 10e6
    sim = LearnedSimulator(load_config("sgunet_deformable_plate").model)
    _, report = make_prepare("abcd-mini", "uniform")(sim)
    inits = [r["init"] for r in report["transfer"]["tensors"].values()]
    assert inits.count("mean") > 0 and inits.count("random") > 0
