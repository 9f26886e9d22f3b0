"""The teacher skill: proprioception history + commanded axis + privileged info → action, z.

Keys (batch ``[B]``; ``N`` = ``history_steps``, default 3):

* in: ``("history", "joint_pos")`` [B, N, 16], ``("history", "joint_target")`` [B, N, 16]
  (longer/shorter histories are cut/padded, see ``history.last_steps``), ``"rot_axis"``
  [B, 3], ``"priv_info"`` [B, priv_dim].
* out: ``("skill", "action")`` [B, 16] (deterministic action, unbounded; the env clamps),
  ``("skill", "z")`` [B, 8] (extrinsics latent in [-1, 1]).

The skill comes in two halves, so that a planner can read z_t before it picks the axis:
:meth:`TeacherSkill.latent` writes z from ``"priv_info"`` alone (the extrinsics MLP never sees
the axis), and :meth:`TeacherSkill.act` writes the action from the proprioception,
``"rot_axis"`` and that z. Calling the module runs both.

Joint positions are expected scaled to [-1, 1] by the joint limits (the env stack does it); the
actor and the critic then normalise their proprioception by running statistics, clipped to ±5
(``RunningObsNorm``, learnt in the PPO update only), as HORA does. Use
``skill_policy.make_skill_ppo_actor`` to train it with PPO and ``make_teacher_critic`` for the
value.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> cfg = TeacherConfig()
    >>> td = TensorDict({("history", "joint_pos"): torch.zeros(2, 3, 16),
    ...     ("history", "joint_target"): torch.zeros(2, 3, 16), "rot_axis": torch.zeros(2, 3),
    ...     "priv_info": torch.zeros(2, cfg.priv_dim)}, [2])
    >>> skill = make_teacher_skill(cfg)
    >>> skill(td)["skill", "z"].shape
    torch.Size([2, 8])
    >>> z = skill.latent(td.select("priv_info"))["skill", "z"]  # no axis needed
    >>> torch.equal(z, td["skill", "z"])
    True
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ValueOperator

from dexhier import keys
from dexhier.modules.history import flat_last_steps
from dexhier.modules.networks import build_mlp, check_activation, check_widths
from dexhier.modules.obs_norm import ObsNormView, RunningObsNorm


@dataclass
class TeacherConfig:
    """Teacher skill sizes (HORA's defaults).

    Args:
        num_joints: joints of the hand (16 for Allegro).
        history_steps: proprioception steps fed to the policy (3).
        priv_dim: width of ``priv_info`` (default 9: scale, mass, friction, centre of mass 3,
            position 3); set it to whatever the env emits.
        latent_dim: width of the extrinsics latent z (8).
        extrinsics_hidden: hidden widths of the privileged-info MLP (then ``latent_dim``, tanh).
        actor_hidden: hidden widths of the actor (and critic) MLP.
        activation: hidden activation name.
        normalize_obs: normalise the proprioception by running statistics (HORA: yes).
        obs_clip: bound of the normalised proprioception (HORA: 5).
    """

    num_joints: int = 16
    history_steps: int = 3
    priv_dim: int = 9
    latent_dim: int = 8
    extrinsics_hidden: tuple[int, ...] = (256, 128)
    actor_hidden: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    normalize_obs: bool = True
    obs_clip: float = 5.0

    def __post_init__(self):
        for name in ("num_joints", "history_steps", "priv_dim", "latent_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"TeacherConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.obs_clip <= 0:
            raise ValueError(f"TeacherConfig.obs_clip must be > 0, got {self.obs_clip}")
        check_widths(self.extrinsics_hidden, field="TeacherConfig.extrinsics_hidden")
        check_widths(self.actor_hidden, field="TeacherConfig.actor_hidden")
        check_activation(self.activation, field="TeacherConfig.activation")

    @property
    def proprio_dim(self) -> int:
        return 2 * self.num_joints * self.history_steps

    @property
    def policy_in_dim(self) -> int:
        """Actor input width: proprioception history + axis (3) + z."""
        return self.proprio_dim + 3 + self.latent_dim


def _proprio_norm(config: TeacherConfig) -> nn.Module:
    return RunningObsNorm(config.proprio_dim, clip=config.obs_clip) if config.normalize_obs else nn.Identity()


def _proprio(config: TeacherConfig, joint_pos_hist, joint_target_hist) -> torch.Tensor:
    steps = config.history_steps
    return torch.cat([flat_last_steps(joint_pos_hist, steps), flat_last_steps(joint_target_hist, steps)], -1)


class TeacherSkillNet(nn.Module):
    """Tensor-level teacher network; ``forward`` returns ``(action [B,16], z [B,8])``.

    :meth:`latent` and :meth:`act` are its two halves: z from the privileged info, then the
    action from [proprioception, axis, z].

    Args:
        config: a :class:`TeacherConfig`.
    """

    def __init__(self, config: TeacherConfig):
        super().__init__()
        self.config = config
        self.extrinsics = build_mlp(
            config.priv_dim, config.extrinsics_hidden, config.latent_dim,
            activation=config.activation, final_activation="tanh",
        )  # fmt: skip
        self.actor = build_mlp(
            config.policy_in_dim, config.actor_hidden, config.num_joints, activation=config.activation
        )
        self.obs_norm = _proprio_norm(config)

    def latent(self, priv_info: torch.Tensor) -> torch.Tensor:
        """z [B, latent_dim] in [-1, 1] from ``priv_info`` [B, priv_dim]."""
        return self.extrinsics(priv_info)

    def act(self, joint_pos_hist, joint_target_hist, rot_axis, z) -> torch.Tensor:
        """The action [B, 16] from the joint histories, the axis [B, 3] and z [B, latent_dim]."""
        proprio = self.obs_norm(_proprio(self.config, joint_pos_hist, joint_target_hist))
        return self.actor(torch.cat([proprio, rot_axis, z], dim=-1))

    def forward(self, joint_pos_hist, joint_target_hist, rot_axis, priv_info):
        z = self.latent(priv_info)
        return self.act(joint_pos_hist, joint_target_hist, rot_axis, z), z


TEACHER_IN_KEYS = [
    keys.history_key(keys.JOINT_POS),
    keys.history_key(keys.JOINT_TARGET),
    keys.ROT_AXIS,
    keys.PRIV_INFO,
]


class TeacherSkill(TensorDictModule):
    """The deterministic teacher as a ``TensorDictModule`` over :class:`TeacherSkillNet` (keys in
    the module docstring), with its two halves for the hierarchy.

    * :meth:`latent`: ``"priv_info"`` → ``("skill", "z")`` (``latent_in_keys`` → ``latent_out_keys``).
    * :meth:`act`: ``("history", "joint_pos" / "joint_target")``, ``"rot_axis"``,
      ``("skill", "z")`` → ``("skill", "action")`` (``act_in_keys`` → ``act_out_keys``).

    Its parameters are those of the wrapped net (``module.*``), as a plain ``TensorDictModule``'s.

    Args:
        config: a :class:`TeacherConfig`.
    """

    def __init__(self, config: TeacherConfig):
        super().__init__(TeacherSkillNet(config), in_keys=list(TEACHER_IN_KEYS), out_keys=[keys.SKILL_ACTION, keys.SKILL_Z])
        self.latent_in_keys, self.latent_out_keys = [keys.PRIV_INFO], [keys.SKILL_Z]
        joints = [keys.history_key(keys.JOINT_POS), keys.history_key(keys.JOINT_TARGET)]
        self.act_in_keys, self.act_out_keys = [*joints, keys.ROT_AXIS, keys.SKILL_Z], [keys.SKILL_ACTION]

    def latent(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes ``("skill", "z")`` [B, 8] from ``"priv_info"``."""
        tensordict.set(keys.SKILL_Z, self.module.latent(tensordict.get(keys.PRIV_INFO)))
        return tensordict

    def act(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes ``("skill", "action")`` [B, 16] from the joint histories, ``"rot_axis"`` and
        ``("skill", "z")`` (written by :meth:`latent`)."""
        if keys.SKILL_Z not in tensordict.keys(True):
            raise KeyError("TeacherSkill.act reads ('skill', 'z'): run skill.latent(td) first, or call skill(td) "
                           "for both halves")  # fmt: skip
        pos, target, axis, z = (tensordict.get(k) for k in self.act_in_keys)
        tensordict.set(keys.SKILL_ACTION, self.module.act(pos, target, axis, z))
        return tensordict


def make_teacher_skill(config: TeacherConfig | None = None) -> TeacherSkill:
    """Deterministic teacher skill module (see the module docstring for keys and shapes)."""
    return TeacherSkill(config or TeacherConfig())


class _TeacherValueNet(nn.Module):
    # The critic sees the raw privileged info (asymmetric actor-critic) rather than z.
    def __init__(self, config: TeacherConfig, actor_obs_norm: nn.Module | None):
        super().__init__()
        self.config = config
        in_dim = config.proprio_dim + 3 + config.priv_dim
        self.mlp = build_mlp(in_dim, config.actor_hidden, 1, activation=config.activation)
        if isinstance(actor_obs_norm, RunningObsNorm):
            # the actor's statistics, learnt in the actor's pass only: one update per row
            self.obs_norm = ObsNormView(actor_obs_norm)
        elif actor_obs_norm is None:
            self.obs_norm = _proprio_norm(config)
        elif config.normalize_obs:
            raise TypeError(f"make_teacher_critic: obs_norm must be the actor's RunningObsNorm, "
                            f"got {type(actor_obs_norm).__name__}")  # fmt: skip
        else:
            self.obs_norm = nn.Identity()

    def forward(self, joint_pos_hist, joint_target_hist, rot_axis, priv_info):
        proprio = self.obs_norm(_proprio(self.config, joint_pos_hist, joint_target_hist))
        return self.mlp(torch.cat([proprio, rot_axis, priv_info], dim=-1))


def make_teacher_critic(
    config: TeacherConfig | None = None, *, obs_norm: nn.Module | None = None
) -> ValueOperator:
    """Value network on the teacher's inputs; writes ``"state_value"`` [B, 1].

    Args:
        config: a :class:`TeacherConfig` (the actor's).
        obs_norm: the actor's proprioception normaliser (``TeacherSkillNet.obs_norm``). The
            critic then reads the actor's statistics without updating them, so a PPO update
            learns each row once. Without it the critic keeps statistics of its own.
    """
    cfg = config or TeacherConfig()
    return ValueOperator(_TeacherValueNet(cfg, obs_norm), in_keys=list(TEACHER_IN_KEYS))
