"""A model plus its normalisers: the loss of appendix C.2 and the next-step prediction."""
from __future__ import annotations

import logging

import torch
from torch import nn

from ..config import ModelConfig, model_config
from ..graph.batch import GraphBatch
from ..graph.features import displacement_columns, edge_inputs, history_columns
from ..graph.records import ModelInputs
from ..models import build_model, input_sizes
from .device import autocast, check_precision
from .normalization import GraphNormalizers

log = logging.getLogger(__name__)


class LearnedSimulator(nn.Module):
    """``model_cfg`` (a :class:`~sgunet.config.ModelConfig`, or its dictionary) -> model +
    normalisers. ``precision`` ``bf16`` runs the model under bf16 autocast; normalisers, targets,
    loss (and the optimiser state) stay fp32. ``node_displacement: false`` zeroes the x^t - x^0
    node features (the paper has them; without them the model sees deformation only through the
    edges' x_ij^t vs x_ij^0). ``history``: the inputs also hold the last step's motion x^t - x^{t-1}
    (``history`` tells the data and rollout code to build them). ``edge_strain`` and
    ``edge_lookahead``: the edge inputs also hold the columns that
    :func:`~sgunet.graph.features.edge_inputs` derives (beyond the paper). ``target:
    displacement``: the model predicts each
    node's displacement from rest x^{t+1} - x^0 instead of the step Delta x = x^{t+1} - x^t (the
    paper's); Delta x is then that minus x^t - x^0 (beyond the paper: a frictionless quasi-static
    state is a function of the load, so an error made at one step need not carry over to the next).
    ``target: step_change`` (with ``history``): the model predicts how the step differs from the
    last one, Delta x - (x^t - x^{t-1}), the second difference that MeshGraphNets' cloth model
    predicts as an acceleration (beyond the paper: under a steadily moving obstacle consecutive load
    steps are nearly alike, so the change is a small target that an error of a fixed share of the
    target's spread leaves small).
    ``loss_and_delta`` and ``predict_delta`` give Delta x either way. ``edge_loss`` > 0 adds that
    weight times the MSE of the targets' differences along mesh edges (beyond the paper: errors
    that differ between neighbours are what crumples a thin plate, and they are a small part of
    the per-node MSE); with ``edge_loss_per_length`` each edge's error is divided by its rest length
    over the mean rest length of the batch's edges, so that the loss measures the error of the
    displacement gradient, the quantity the strain error sees (a short edge strains more than a long
    one for the same error). ``contact_weight`` > 0 weights the node loss by 1 + that at element nodes with
    a contact edge and at their vertices (beyond the paper: the load enters the plate there, and the
    first contact is where a rollout starts to fall behind)."""

    def __init__(self, model_cfg: ModelConfig | dict, loss_on_elements: bool = True, precision: str = "fp32",
                 edge_loss: float = 0.0, contact_weight: float = 0.0, edge_loss_per_length: bool = False):
        super().__init__()
        self.config = model_config(model_cfg)
        self.model = build_model(self.config)
        self.history, self.dim = self.config.history, self.config.dim
        self.normalizers = GraphNormalizers(input_sizes(self.config))
        self.loss_on_elements = loss_on_elements
        self.edge_loss, self.edge_loss_per_length = float(edge_loss), bool(edge_loss_per_length)
        self.contact_weight = float(contact_weight)
        self.precision = check_precision(precision)
        self.target = self.config.target
        self.displacement = displacement_columns(self.dim)
        self.hidden_columns = [] if self.config.node_displacement else list(self.displacement.items())
        # kept out of the module tree (and so out of state_dict): the compiled view shares the weights
        object.__setattr__(self, "_compiled", None)

    def compile(self) -> "LearnedSimulator":
        """Run the model through ``torch.compile`` (Inductor) from now on, with dynamic shapes
        because contact edges change every step. Compiling happens at the first call (minutes on a
        CPU); if it fails there (no C++ compiler, an op Inductor cannot lower) the simulator logs
        why and stays eager. Weights, checkpoints and results are those of the eager model."""
        object.__setattr__(self, "_compiled", torch.compile(self.model, dynamic=True))
        return self

    @property
    def device(self) -> torch.device:
        """Where the weights are."""
        return next(self.parameters()).device

    def _inputs(self, batch: GraphBatch, accumulate: bool = False) -> ModelInputs:
        edge_attr = edge_inputs(batch, self.dim, self.config.edge_strain, self.config.edge_lookahead)
        inputs = self.normalizers.inputs(batch, accumulate, edge_attr)
        for key, columns in self.hidden_columns:
            hidden = getattr(inputs, key).clone()
            hidden[:, columns] = 0.0
            inputs = inputs._replace(**{key: hidden})
        return inputs

    def _model(self, batch, inputs):
        with autocast(self.device, self.precision):
            if self._compiled is not None:
                try:
                    pred_mesh, pred_elem = self._compiled(batch, inputs)
                    return pred_mesh.float(), pred_elem.float()
                except Exception as err:  # noqa: BLE001 - any compiler failure falls back to eager
                    log.warning("torch.compile failed, running eager: %s", str(err).splitlines()[0][:200])
                    object.__setattr__(self, "_compiled", None)
            pred_mesh, pred_elem = self.model(batch, inputs)
        return pred_mesh.float(), pred_elem.float()

    def _offsets(self, batch: GraphBatch) -> tuple[torch.Tensor, torch.Tensor] | tuple[float, float]:
        """What the model's targets add to Delta x of mesh and element nodes [N, d], [C, d] (read
        from the raw features): x^t - x^0 for ``target: displacement``, -(x^t - x^{t-1}) for
        ``step_change``, 0 for ``delta``."""
        if self.target == "delta":
            return 0.0, 0.0
        if self.target == "step_change":
            last = history_columns(self.dim)
            return -batch.x_mesh[:, last["x_mesh"]], -batch.x_elem[:, last["x_elem"]]
        return batch.x_mesh[:, self.displacement["x_mesh"]], batch.x_elem[:, self.displacement["x_elem"]]

    def forward(self, batch: GraphBatch, accumulate: bool = False) -> torch.Tensor:
        """Training loss: MSE of the normalised targets (Delta x, or the displacement from rest with
        ``target: displacement``) over non-kinematic V^M (and V^E)."""
        return self.loss_and_delta(batch, accumulate)[0]

    def loss_and_delta(self, batch: GraphBatch, accumulate: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """The training loss (``forward``) and the predicted Delta x of mesh nodes in data units
        [N, d], with gradient: an unrolled training step goes on from that prediction."""
        inputs = self._inputs(batch, accumulate)
        offset_mesh, offset_elem = self._offsets(batch)
        target_mesh, target_elem = batch.target_mesh + offset_mesh, batch.target_elem + offset_elem
        if accumulate:
            self.normalizers.target_mesh.accumulate(target_mesh[batch.mask_mesh])
            self.normalizers.target_elem.accumulate(target_elem[batch.mask_elem])
        pred_mesh, pred_elem = self._model(batch, inputs)
        scaled_mesh = self.normalizers.target_mesh(target_mesh)
        weight_mesh, weight_elem = self._node_weights(batch)
        total = (weight_mesh[:, None] * (pred_mesh - scaled_mesh) ** 2).sum()
        count = weight_mesh.sum()
        if self.loss_on_elements:
            err_elem = (pred_elem - self.normalizers.target_elem(target_elem)) ** 2
            total = total + (weight_elem[:, None] * err_elem).sum()
            count = count + weight_elem.sum()
        loss = total / count.clamp(min=1)
        if self.edge_loss > 0:
            loss = loss + self.edge_loss * self._edge_error(batch, pred_mesh, scaled_mesh, self.edge_loss_per_length)
        return loss, self.normalizers.target_mesh.inverse(pred_mesh) - offset_mesh

    def _node_weights(self, batch: GraphBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Loss weight of each mesh node [N] and element node [C]: 0 at nodes left out of the loss
        (the masks), 1 + ``contact_weight`` at element nodes with a contact edge and at their
        vertices, 1 elsewhere."""
        weight_mesh, weight_elem = batch.mask_mesh.float(), batch.mask_elem.float()
        if self.contact_weight > 0:
            touching_elem = torch.zeros_like(batch.mask_elem)
            touching_elem[batch.edge_sets["contact"].index.flatten()] = True
            mesh, elem = batch.edge_sets["me"].index
            touching_mesh = torch.zeros_like(batch.mask_mesh)
            touching_mesh[mesh[touching_elem[elem]]] = True
            weight_mesh = weight_mesh * (1.0 + self.contact_weight * touching_mesh.float())
            weight_elem = weight_elem * (1.0 + self.contact_weight * touching_elem.float())
        return weight_mesh, weight_elem

    @staticmethod
    def _edge_error(batch: GraphBatch, pred: torch.Tensor, target: torch.Tensor, per_length: bool = False) -> torch.Tensor:
        """Squared error of (pred_i - pred_j) - (target_i - target_j), mean over mesh edges (i, j) with at least one
        predicted end; a kinematic end takes its prescribed target [N, d] -> scalar. ``per_length``: each
        edge's error divided by its rest length |X_i - X_j| over the mean rest length of the scored edges."""
        pred = torch.where(batch.mask_mesh[:, None], pred, target)
        mm = batch.edge_sets["mm"]
        src, dst = mm.index
        scored = batch.mask_mesh[src] | batch.mask_mesh[dst]
        err = ((pred[src] - pred[dst]) - (target[src] - target[dst]))[scored] ** 2
        if per_length:
            rest = mm.features[scored, pred.shape[1]]  # the rest length column of the mm edge features
            err = err * (rest.mean() / rest)[:, None] ** 2
        return err.sum() / scored.sum().clamp(min=1)  # summed over dimensions, as the node loss

    @torch.no_grad()
    def predict_delta(self, batch: GraphBatch) -> torch.Tensor:
        """Delta x of mesh nodes in data units [N, d] (on the simulator's device)."""
        pred_mesh, _ = self._model(batch, self._inputs(batch))
        return self.normalizers.target_mesh.inverse(pred_mesh) - self._offsets(batch)[0]
