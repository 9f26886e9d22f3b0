"""``PPOLearner``: GAE, ClipPPOLoss, minibatches from an on-device buffer, adaptive-KL Adam.

One :meth:`PPOLearner.update` consumes one collected batch ``[num_worlds, horizon]`` (as the
``Collector`` returns it over an already-batched env):

1. GAE (γ, λ) with the critic on the root and ``"next"`` observations. TorchRL's GAE
   bootstraps from ``("next", "terminated")``, so a timed-out episode keeps the value of its
   last observation, and ``("next", "done")`` cuts the trace. A sim fault is truncated too,
   but its world is rewound to its episode's start before it is observed, so that one step
   bootstraps from the start state's value (faults are rare, and there is no valid post-fault
   state to bootstrap from).
2. Optional value normalisation (``value_norm``): the critic learns running-normalised returns.
3. ``epochs`` passes of shuffled minibatches (``SamplerWithoutReplacement`` over a
   ``LazyTensorStorage`` on the batch's device, holding only the keys the loss reads),
   advantages standardised over the batch (HORA) or per minibatch, clipped value loss, global gradient clipping and,
   optionally, HORA's adaptive-KL rate, stepped once per epoch on the epoch's mean ``"kl"``
   (``SyncFreeClipPPOLoss``): against the collecting policy by default, or, with
   ``kl_reference="previous_epoch"``, HORA's: against each row's Gaussian as the loss computed it
   one epoch earlier (one no-grad pass over the batch per update gives the collecting policy's;
   each minibatch step writes its own back). With the teacher's running observation
   normaliser, which moves in the loss's pass, a row's KL also holds the statistics' shift.

With ``config.cuda_graph`` the minibatch step is captured once (``tensordict.nn.CudaGraphModule``,
after one eager warm-up step) and replayed: the step is a few hundred small kernels whose
launches from Python, not the GPU, set its time. Adam then runs with ``capturable=True``.

Several ranks (``dexhier.distributed``, under torchrun): each rank updates on its own batch and
the ranks stay in step. The gradients are averaged (one all-reduce of a flat buffer, captured
with the rest of the step in its CUDA graph), the batch-wide advantage standardisation and the
value statistics use the moments of every rank's batch, and the adaptive rate steps on the
ranks' mean KL; the teacher's observation normaliser pools its rows likewise
(``RunningObsNorm``). Every rank's minibatches have the same size, so an update on R ranks is
the update of one process on the union of their batches, each of its minibatches the union of
the ranks' (to float rounding). The minibatch-wide advantage standardisation
(``advantage_norm_scope="minibatch"``) is refused with several ranks: it would standardise each
rank's share alone.

Metrics come back as 0-d tensors (no host sync); call ``float()`` only when logging.

Example:
    See ``tests/test_objectives_ppo.py`` (a toy point-reaching env learnt with this class).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import CompositeDistribution, CudaGraphModule, TensorDictModuleBase
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from dexhier import distributed
from dexhier.objectives.adaptive_lr import AdaptiveKLLearningRate
from dexhier.objectives.ppo_config import PPOConfig
from dexhier.objectives.ppo_loss import (
    KL_REF_LOC,
    KL_REF_SCALE,
    POLICY_LOC,
    POLICY_SCALE,
    SyncFreeClipPPOLoss,
    gaussian_head,
)
from dexhier.objectives.value_norm import (
    NORM_TARGET,
    NORM_VALUE,
    DenormalizedCritic,
    NormalizedValueCritic,
    RunningMeanStd,
)

_LOGGED = ("kl", "kl_collect", "kl_approx", "clip_fraction", "entropy", "explained_variance")


def make_ppo_loss(actor: TensorDictModuleBase, critic: TensorDictModuleBase, config: PPOConfig, *,
                  normalized_value: bool = False, loss_class: type[ClipPPOLoss] = SyncFreeClipPPOLoss) -> ClipPPOLoss:
    """The learner's clipped PPO loss for ``config`` (``loss_class``: TorchRL's own to compare).

    ``normalized_value``: the critic reads and learns the normalised keys of ``value_norm``.
    """
    loss = loss_class(
        actor, critic, clip_epsilon=config.clip_epsilon, entropy_bonus=config.uses_entropy,
        entropy_coeff=config.entropy_coeff if config.uses_entropy else None,
        critic_coeff=0.5 * config.critic_coeff,  # HORA's 0.5·coeff·(v − R)²; TorchRL's "l2" has no ½
        loss_critic_type="l2",
        normalize_advantage=config.normalize_advantage and config.advantage_norm_scope == "minibatch",
        clip_value=config.clip_epsilon if config.clip_value else None,
        functional=False,  # no vmap/meta-RL here, and less host time per minibatch
        # HORA's bounds loss is ours alone (TorchRL's class, for comparisons, has none)
        **({"bounds_coeff": config.bounds_coeff, "bounds": config.bounds_limit}
           if issubclass(loss_class, SyncFreeClipPPOLoss) else {}),
    )  # fmt: skip
    if normalized_value:
        loss.set_keys(value=NORM_VALUE, value_target=NORM_TARGET)
    return loss


class PPOLearner:
    """PPO on TorchRL parts for one actor-critic pair.

    Args:
        actor: a ``ProbabilisticActor`` (Gaussian or composite) with ``return_log_prob``.
        critic: a module writing ``"state_value"`` [B, 1].
        config: :class:`PPOConfig`.
        frames_per_batch: frames in each collected batch (num_worlds × horizon).
        device: where the buffer lives (the collector's storing device).
    """

    def __init__(self, actor: TensorDictModuleBase, critic: TensorDictModuleBase, *, config: PPOConfig,
                 frames_per_batch: int, device: torch.device | str) -> None:
        config.check_batch(frames_per_batch)
        if distributed.world_size() > 1 and config.normalize_advantage and config.advantage_norm_scope == "minibatch":
            raise ValueError("ppo.advantage_norm_scope='minibatch' with several ranks would standardise each rank's "
                             "share of a minibatch alone; use ppo.advantage_norm_scope=batch (pooled over the ranks)")
        if config.kl_reference == "previous_epoch" and issubclass(getattr(actor, "distribution_class", object),
                                                                   CompositeDistribution):
            raise ValueError("ppo.kl_reference=previous_epoch needs a single Gaussian action head; this actor's "
                             "distribution is composite (use ppo.kl_reference=collect)")
        self.config, self.device = config, torch.device(device)
        if config.cuda_graph and self.device.type != "cuda":
            raise ValueError(f"PPOConfig.cuda_graph needs a CUDA device, got {self.device}; set ppo.cuda_graph=false")
        self.value_norm = RunningMeanStd(momentum=config.value_norm_momentum).to(self.device) if config.normalize_value else None
        loss_critic = NormalizedValueCritic(critic) if self.value_norm is not None else critic
        self.gae_critic = DenormalizedCritic(loss_critic, self.value_norm) if self.value_norm is not None else critic
        self.gae = GAE(gamma=config.gamma, lmbda=config.lmbda, value_network=self.gae_critic, average_gae=False)
        self.loss = make_ppo_loss(actor, loss_critic, config, normalized_value=self.value_norm is not None)
        self.params = [p for p in self.loss.parameters() if p.requires_grad]
        lr = torch.tensor(config.lr, device=self.device) if config.adaptive_kl else config.lr
        # fused: one kernel for every parameter instead of a few per tensor (CUDA host time);
        # capturable: its step count stays on the device, so the step can sit in a CUDA graph
        self.optimizer = torch.optim.Adam(self.params, lr=lr, fused=self.device.type == "cuda",
                                          capturable=config.cuda_graph)  # fmt: skip
        self.schedule = (AdaptiveKLLearningRate(self.optimizer, lr=config.lr, target_kl=config.target_kl,
                                                lr_min=config.lr_min, lr_max=config.lr_max,
                                                factor=config.kl_lr_factor)
                         if config.adaptive_kl else None)  # fmt: skip
        self.gradients = distributed.AveragedGradients(self.optimizer, self.params)
        self.minibatches_per_epoch = frames_per_batch // config.minibatch_size
        self.buffer_keys = self._minibatch_keys()
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(frames_per_batch, device=self.device),
            sampler=SamplerWithoutReplacement(drop_last=True), batch_size=config.minibatch_size,
        )  # fmt: skip
        self._graphed_step: CudaGraphModule | None = None

    def _minibatch_keys(self) -> list:
        """What the loss reads once GAE is done: its root in-keys and the GAE outputs.

        The ``"next"`` entries only feed GAE, and the rest of a batch (depth frames, the env's
        info, long histories no network reads) would only cost memory: at 16,384 worlds with
        depth, a full copy of the planner batch is ~7 GB.
        """
        tk = self.loss.tensor_keys
        root = [k for k in self.loss.in_keys if not (isinstance(k, tuple) and k[0] == "next")]
        return list(dict.fromkeys([*root, tk.advantage, tk.value_target, tk.value]))

    @torch.no_grad()
    def compute_advantage(self, batch: TensorDictBase) -> TensorDictBase:
        """GAE on ``batch`` [N, T] in place; with value normalisation also the normalised keys,
        and the batch-wide advantage standardisation (``advantage_norm_scope="batch"``)."""
        self.gae(batch)
        if self.config.normalize_advantage and self.config.advantage_norm_scope == "batch":
            adv = batch.get("advantage")
            if distributed.world_size() > 1:  # over every rank's batch
                mean, var, _ = distributed.pooled_mean_var(adv, unbiased=True)
                batch.set("advantage", (adv - mean) / var.sqrt().clamp_min(1e-8))
            else:
                batch.set("advantage", (adv - adv.mean()) / adv.std().clamp_min(1e-8))
        if self.value_norm is not None:
            self.value_norm.update(batch.get("value_target"))
            batch.set(NORM_TARGET, self.value_norm.normalize(batch.get("value_target")))
            batch.set(NORM_VALUE, self.value_norm.normalize(batch.get("state_value")))
        return batch

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """One PPO update on a collected batch; returns mean metrics (0-d tensors)."""
        self.compute_advantage(batch)
        self.buffer.empty()
        self.buffer.extend(batch.select(*self.buffer_keys).reshape(-1))
        sums: dict[str, torch.Tensor] = {}
        steps = self.config.epochs * self.minibatches_per_epoch
        step = self._graph_step() if self.config.cuda_graph else self.minibatch_step
        # HORA's reference: each row's Gaussian as the loss last computed it, from the collecting policy on
        reference = self._policy_gaussian() if self.config.kl_reference == "previous_epoch" else None
        for _ in range(self.config.epochs):
            epoch_kl = 0.0
            for _ in range(self.minibatches_per_epoch):
                if reference is None:
                    row = step(self.buffer.sample())
                else:
                    minibatch, info = self.buffer.sample(return_info=True)
                    index = info["index"]
                    minibatch.set(KL_REF_LOC, reference[0][index])
                    minibatch.set(KL_REF_SCALE, reference[1][index])
                    row = step(minibatch)
                    reference[0][index] = row.pop(POLICY_LOC)  # copied out before the next replay
                    reference[1][index] = row.pop(POLICY_SCALE)
                epoch_kl = epoch_kl + row["kl"]
                for k, v in row.items():
                    sums[k] = sums.get(k, 0.0) + v
            if self.schedule is not None:  # HORA adapts once per epoch, on the epoch's mean KL
                kl = epoch_kl / self.minibatches_per_epoch
                self.schedule.step(distributed.all_reduce_mean_(kl) if distributed.world_size() > 1 else kl)
        metrics = {k: v / steps for k, v in sums.items()}
        metrics["lr"] = self.schedule.lr.clone() if self.schedule is not None else torch.tensor(self.config.lr)
        metrics["advantage_std"] = batch.get("advantage").std()
        metrics["value_target_mean"] = batch.get("value_target").mean()
        return metrics

    @torch.no_grad()
    def _policy_gaussian(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The current (collecting) policy's Gaussian (loc, scale) [frames, A] on every row of
        the buffer, in minibatch-sized chunks: the first reference of
        ``kl_reference="previous_epoch"``."""
        data, size = self.buffer.storage[:len(self.buffer)], self.config.minibatch_size
        heads = [gaussian_head(self.loss.actor_network.get_dist(data[i:i + size].clone(False)))
                 for i in range(0, data.shape[0], size)]
        return torch.cat([h.loc for h in heads]), torch.cat([h.scale for h in heads])

    def minibatch_step(self, minibatch: TensorDictBase) -> dict[str, torch.Tensor]:
        """Loss, backward, clipping and the optimizer step on one minibatch; its metrics.

        Free of host synchronisation on CUDA (``tests/test_gpu.py`` checks it), so the host
        queues the next minibatch while the GPU still works on this one.
        """
        out = self.loss(minibatch)
        losses = {k: v for k, v in out.items() if isinstance(k, str) and k.startswith("loss_")}
        total = sum(losses.values())
        self.gradients.zero_()
        total.backward()
        self.gradients.average_()  # several ranks: the mean of their gradients (one all-reduce)
        grad_norm = torch.nn.utils.clip_grad_norm_(self.params, self.config.max_grad_norm)
        self.optimizer.step()
        row = {**{k: v.detach() for k, v in losses.items()}, "grad_norm": grad_norm.detach()}
        row.update({k: out.get(k).detach() for k in (*_LOGGED, POLICY_LOC, POLICY_SCALE) if k in out.keys()})
        return row

    def _graph_step(self) -> CudaGraphModule:
        """The minibatch step as a CUDA graph: its first call runs eagerly (warm-up), the second
        runs the step and captures it, and later calls replay the capture."""
        if self._graphed_step is None:
            def step(minibatch: TensorDictBase) -> TensorDictBase:
                return TensorDict(self.minibatch_step(minibatch), batch_size=[])

            self._graphed_step = CudaGraphModule(step, warmup=2, in_keys=[], out_keys=[], device=self.device)
        return self._graphed_step

    def state_dict(self) -> dict:
        """Networks, optimizer, learning rate and value statistics (for checkpoints)."""
        state = {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict()}
        if self.schedule is not None:
            state["schedule"] = self.schedule.state_dict()
        if self.value_norm is not None:
            state["value_norm"] = self.value_norm.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        if self.schedule is not None:
            self.schedule.load_state_dict(state["schedule"])
        if self.value_norm is not None:
            self.value_norm.load_state_dict(state["value_norm"])
        self._graphed_step = None  # the optimizer's state tensors are new: capture again
