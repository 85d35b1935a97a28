"""The library classes this project changes, in one place: what each changes, why, and what it mirrors.

    CompiledReLU        nn.ReLU whose backward Inductor compiles without boolean masks (compiled update)
    AnnealedOU          TorchRL's OU exploration, its `step(frames)` annealing in closed form
    tanh_module_map, tanh_normal_map, ou_noise
                        TanhModule's, TanhNormal's and the OU process's formulas on plain tensors, for the
                        fused collection step (`vessel_env.training.collection`)
    FusedSoftUpdate     TorchRL's SoftUpdate, as one foreach lerp
    PenalisedDDPGLoss   TorchRL's DDPGLoss, plus a pre-tanh penalty read off its actor forward
    PenalisedTD3Loss    TorchRL's TD3Loss, plus the same penalty (both from _PreactivationPenalty)
    NStepTargets        TorchRL's MultiStep, carrying the bootstrap step's `terminated`

Where a class copies upstream code (a method body or formulas), `UPSTREAM` holds the SHA-256 of the
upstream source it mirrors, as `inspect.getsource` gives it in the pinned TorchRL (0.14.1);
tests/test_overrides.py fails when an upgrade changes it, so that the copy is looked at again.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from tensordict import TensorDictBase
from torch import Tensor, nn
from torchrl.data.postprocs import MultiStep
from torchrl.modules import OrnsteinUhlenbeckProcessModule
from torchrl.objectives import DDPGLoss, SoftUpdate, TD3Loss


class _ReLUFromOutput(torch.autograd.Function):
    """relu, with its backward written on the saved output: grad * sign(out).

    For out = relu(x) >= 0 this is threshold_backward(grad, out, 0), the gradient of nn.ReLU
    (0 at x <= 0). Written this way, Inductor fuses the mask into the multiply instead of saving
    a boolean mask in the forward; on the AVX-512 CPU here its kernels that store or load
    boolean masks ran ~10x slower than eager (docs/performance.md, Update).
    """

    @staticmethod
    def forward(x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        ctx.save_for_backward(output)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (out,) = ctx.saved_tensors
        return grad * out.sign()


class CompiledReLU(nn.ReLU):
    """nn.ReLU for networks trained through torch.compile (`train.compile_update=true`).

    With gradients it goes through `_ReLUFromOutput`; without (collection, evaluation) and under
    `torch.jit.trace` (the actor export) it is torch.relu. Eagerly the autograd Function's Python
    overhead made the update ~5 % slower, so eager training keeps nn.ReLU; the two have the same
    values and gradients and no parameters, so checkpoints load into either.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.jit.is_tracing() or not (torch.is_grad_enabled() and x.requires_grad):
            return torch.relu(x)
        return _ReLUFromOutput.apply(x)


class AnnealedOU(OrnsteinUhlenbeckProcessModule):
    """TorchRL's OU exploration module, with `step(frames)` annealing eps in one operation.

    The parent's `step(frames)` runs one tensor operation per frame (16,000 per iteration of the
    default run, ~60 ms); this is its closed form, eps <- max(eps_end, eps - frames * decrement).
    """

    def step(self, frames: int = 1) -> None:
        decrement = (self.eps_init - self.eps_end) / self.annealing_num_steps
        self.eps.data.copy_(torch.maximum(self.eps_end, self.eps - frames * decrement))


def tanh_module_map(x: Tensor, low: float | Tensor, high: float | Tensor) -> Tensor:
    """TorchRL's TanhModule on a plain tensor (its `clamp=False` default): tanh onto [low, high]."""
    return low + (high - low) * (x.tanh() + 1) / 2


def tanh_normal_map(x: Tensor, low: float | Tensor, high: float | Tensor) -> Tensor:
    """TorchRL's TanhNormal transforms on a plain tensor: its safe tanh (clamped inside (-1, 1) by the
    dtype's resolution), then the affine map onto [low, high]."""
    squashed = x.tanh()
    lim = 1.0 - torch.finfo(squashed.dtype).resolution  # SafeTanhTransform's clamp
    return (high + low) / 2 + (high - low) / 2 * squashed.clamp(-lim, lim)


def ou_noise(prev_noise: Tensor, steps: Tensor, gaussian: Tensor, ou: OUConstants) -> Tensor:
    """One step of TorchRL's Ornstein-Uhlenbeck noise (`_OrnsteinUhlenbeckProcess.add_sample`, x0 = 0):
    prev + theta (mu - prev) dt + sigma(steps) sqrt(dt) N(0, 1), sigma annealed as its `current_sigma`."""
    sigma = (ou.sigma_slope * steps.unsqueeze(-1) + ou.sigma_start).clamp_min(ou.sigma_min)
    return prev_noise + ou.theta * (ou.mu - prev_noise) * ou.dt + sigma * math.sqrt(ou.dt) * gaussian


class OUConstants(NamedTuple):
    """The constants of a TorchRL OU process (its theta, mu, m, c, sigma_min, dt), as plain floats."""

    theta: float
    mu: float
    sigma_slope: float  # the process's m: sigma falls linearly with the steps since the episode start
    sigma_start: float  # its c
    sigma_min: float
    dt: float

    @classmethod
    def of(cls, ou: OrnsteinUhlenbeckProcessModule) -> OUConstants:
        process = ou.ou
        if process.x0 != 0:
            raise ValueError(f"the fused collection supports an OU process starting at x0 = 0, got {process.x0}")
        values = (process.theta, process.mu, process.m, process.c, process.sigma_min, process.dt)
        return cls(*(float(v) for v in values))


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's SoftUpdate, target <- (1 - tau) target + tau source, as one `torch._foreach_lerp_`.

    Changes `step()` only. SoftUpdate.step lerps leaf by leaf through TensorDict indexing, ~2 ms per
    update for the paper's networks on this CPU; a TensorDict `lerp_` of the target parameters onto
    the sources (LeanRL's way) ~170 us; this one lerp over flat lists of the weights ~40 us (both
    measured on the 2-core CPU, 3000 calls each). The pairs are read from the loss's public
    `<network>_params` and `target_<network>_params`, weights only (as upstream; buffers such as the
    observation scale are not blended); the arithmetic is upstream's
    `_step`, `p_target.data.lerp_(p_source.data, 1 - eps)`.
    """

    NETWORKS = ("actor_network", "value_network", "qvalue_network")  # DDPG's, and TD3's / SAC's critic
    _pairs: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError("FusedSoftUpdate must be initialized (init_()) before step()")
        if self._pairs is None:
            sources, targets = [], []
            for name in self.NETWORKS:
                target = getattr(self.loss_module, f"target_{name}_params", None)
                if target is None:
                    continue
                source = getattr(self.loss_module, f"{name}_params").flatten_keys()
                for key, value in target.flatten_keys().items():
                    if isinstance(source.get(key), nn.Parameter):  # as upstream: weights, not buffers
                        sources.append(source.get(key).data)
                        targets.append(value.data)
            self._pairs = (sources, targets)
        sources, targets = self._pairs
        torch._foreach_lerp_(targets, sources, 1 - self.eps)


class _PreactivationPenalty:
    """`loss_preactivation` = c * mean(pre-tanh actor output ** 2), for a loss whose bounded actor
    writes its pre-tanh output to `preactivation_key` (`action_param`).

    The penalty is read from the actor forward that the actor loss already runs, so it costs no
    extra network call; with c = 0 the loss is its parent's exactly and no `loss_preactivation` is
    written. Put before the TorchRL loss in the bases.
    """

    def __init__(self, *args, preactivation_penalty: float = 0.0, preactivation_key: str = "action_param", **kwargs):
        super().__init__(*args, **kwargs)
        self.preactivation_penalty = float(preactivation_penalty)
        self.preactivation_key = preactivation_key

    def _add_penalty(self, actor_output: TensorDictBase, metadata: dict) -> None:
        if self.preactivation_penalty > 0:
            pre_tanh = actor_output.get(self.preactivation_key)
            metadata["loss_preactivation"] = self.preactivation_penalty * pre_tanh.pow(2).mean()


class PenalisedDDPGLoss(_PreactivationPenalty, DDPGLoss):
    """TorchRL's DDPGLoss, plus the pre-tanh penalty (`_PreactivationPenalty`). `loss_actor` below is
    TorchRL 0.14's `DDPGLoss.loss_actor` with the penalty read off its intermediate tensordict.
    """

    def loss_actor(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        weights = self._maybe_get_priority_weight(tensordict)
        td_copy = tensordict.select(*self.actor_in_keys, *self.value_exclusive_keys, strict=False).detach()
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            td_copy = self.actor_network(td_copy)
        with self._cached_detached_value_params.to_module(self.value_network, preserve_module_state=False):
            td_copy = self.value_network(td_copy)
        loss_actor = -td_copy.get(self.tensor_keys.state_action_value).squeeze(-1)
        loss_actor = self._reduce_loss(loss_actor, tensordict=tensordict, weights=weights)
        metadata = {}
        self._add_penalty(td_copy, metadata)
        self._clear_weakrefs(
            tensordict,
            loss_actor,
            "value_network_params",
            "target_value_network_params",
            "target_actor_network_params",
            "actor_network_params",
        )
        return loss_actor, metadata


class PenalisedTD3Loss(_PreactivationPenalty, TD3Loss):
    """TorchRL's TD3Loss, plus the pre-tanh penalty (`_PreactivationPenalty`): TD3's bounded actor
    saturates as DDPG's does without it (docs/learners.md). `actor_loss` below is TorchRL 0.14's
    `TD3Loss.actor_loss` with the penalty read off its actor forward.
    """

    def actor_loss(self, tensordict) -> tuple[torch.Tensor, dict]:
        weights = self._maybe_get_priority_weight(tensordict)
        tensordict_actor_grad = tensordict.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            tensordict_actor_grad = self.actor_network(tensordict_actor_grad)
        actor_loss_td = tensordict_actor_grad.select(*self.qvalue_network.in_keys, strict=False).expand(
            self.num_qvalue_nets, *tensordict_actor_grad.batch_size
        )
        state_action_value_actor = (
            self._vmap_qvalue_network00(actor_loss_td, self._cached_detach_qvalue_network_params)
            .get(self.tensor_keys.state_action_value)
            .squeeze(-1)
        )
        loss_actor = -(state_action_value_actor[0])
        metadata = {"state_action_value_actor": state_action_value_actor.detach()}
        self._add_penalty(tensordict_actor_grad, metadata)
        loss_actor = self._reduce_loss(loss_actor, tensordict=tensordict, weights=weights)
        self._clear_weakrefs(
            tensordict,
            "actor_network_params",
            "qvalue_network_params",
            "target_actor_network_params",
            "target_qvalue_network_params",
        )
        return loss_actor, metadata


class NStepTargets(torch.nn.Module):
    """TorchRL's `MultiStep` postproc, with the bootstrap step's `terminated` flag carried along.

    MultiStep sums n discounted rewards, moves ("next", observation) n steps ahead (stopping at
    `done`) and writes `steps_to_next_obs`; it leaves ("next", "terminated") at the first step's
    value, so a window that ends in a termination would bootstrap from the terminal state. Here the
    flag is taken from the step the window ends on. Input and output: (ships, time) batches.
    """

    def __init__(self, gamma: float, n_steps: int) -> None:
        super().__init__()
        self.multistep = MultiStep(gamma=gamma, n_steps=n_steps)

    def forward(self, batch: TensorDictBase) -> TensorDictBase:
        terminated = batch.get(("next", "terminated"))
        out = self.multistep(batch)
        time = torch.arange(batch.shape[-1], device=terminated.device).expand(batch.shape)
        last = (time + out.get("steps_to_next_obs").reshape(batch.shape) - 1).unsqueeze(-1)
        out.set(("next", "terminated"), terminated.gather(-2, last))
        return out


# SHA-256 of `inspect.getsource` of the upstream code each override mirrors (TorchRL 0.14.1)
UPSTREAM = {
    "torchrl.objectives.ddpg.DDPGLoss.loss_actor": "f83f9ad6735498e5a20801844d0ccb8d584aa595afd6d931aebc494815c7b32b",
    "torchrl.objectives.td3.TD3Loss.actor_loss": "083e10f6512f675d855dc6a2a7e37f67d482de8c93ad4c834a6d1ff25c67a5ad",
    "torchrl.objectives.utils.SoftUpdate._step": "afb5b5451f414bc06d710a96edebc2a706ace08a8db9b0457be11ca1135d4c8f",
    "torchrl.modules.tensordict_module.actors.TanhModule.forward": "04ecd8c70619835f27a60394f558dcfd442db4df6608ba8c5d343a46b28e5b46",  # noqa: E501
    "torchrl.modules.tensordict_module.exploration._OrnsteinUhlenbeckProcess.add_sample": "bdd0af74f4281447a94b6d39021271951ccee308a287a4fc70575f655c19cf45",  # noqa: E501
    "torchrl.modules.tensordict_module.exploration._OrnsteinUhlenbeckProcess.current_sigma": "925834c1073bb163875323c3990870386ff30f30ad77ed97bc213ddbdb17a6b6",  # noqa: E501
    "torchrl.modules.tensordict_module.exploration.OrnsteinUhlenbeckProcessModule.step": "f5691be06b6884279e2a2cb1bc043e728f6ba439de8b242717d30e315c505a94",  # noqa: E501
}
