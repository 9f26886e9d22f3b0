"""The student skill: a transformer over T = 30 steps of [θ, previous targets, depth embedding].

Keys (batch ``[B]``, ``T`` = ``history_steps``):

* in: ``("history", "joint_pos")`` [B, T, 16] and ``("history", "joint_target")`` [B, T, 16]
  from the env's ``CatFrames`` (the targets in force at step t were set by a_{t-1}, so this is
  the previous-action history); ``"depth"`` [B, 1, H, W], the *current* frame only;
  ``("history", "depth_embedding")`` [B, T, 32], the window of past embeddings up to t-1 (its
  own recurrent state, see ``recurrent``; missing or ``"is_init"`` → filled with the current
  embedding); ``"rot_axis"`` [B, 3].
* out: ``("skill", "action")`` [B, 16], ``("skill", "z")`` [B, 8] (tanh, like the teacher's, for
  distillation by MSE), ``("skill", "encoding")`` [B, d_model], ``"depth_embedding"`` [B, 32],
  and ``("next", "history", "depth_embedding")`` [B, T, 32], the window up to t.

Two halves, so that a planner can read z_t before it picks the axis. :meth:`StudentSkill.latent`
encodes the history *without* the axis (the transformer's summary token is a learned one) and
writes the encoding and z = tanh(MLP(encoding)); :meth:`StudentSkill.act` writes the action
from an MLP over [encoding, axis]. The axis enters only the action head, so z describes the
object and the grasp, the same for every command (STOP's zero axis included), as the
teacher's z (a function of the privileged info) does. Calling the module runs both halves.

Why embeddings and not images: the CNN runs once per step on the current frame and the
history holds 32 floats per step. For 16,384 worlds × 30 steps in float32,
:func:`history_bytes` gives 16,384·30·(16+16+32)·4 B = 126 MB (of which the embedding window is
63 MB), against 16,384·30·40·40·4 B = 3.1 GB for a 40×40 image history, plus ~30× the CNN
activations (its first layer alone, 8×20×20 per frame, would need 6.3 GB with gradients).
The cost is that distillation back-propagates into the CNN through the current frame only;
past embeddings are the stored (detached) ones.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> student = StudentSkill(StudentConfig())
    >>> obs = lambda: TensorDict({("history", "joint_pos"): torch.zeros(2, 30, 16),
    ...     ("history", "joint_target"): torch.zeros(2, 30, 16), "depth": torch.zeros(2, 1, 40, 40)}, [2])
    >>> out = student(obs().set("rot_axis", torch.eye(3)[:2]))
    >>> out["skill", "action"].shape, out["next", "history", "depth_embedding"].shape
    (torch.Size([2, 16]), torch.Size([2, 30, 32]))
    >>> torch.equal(student.latent(obs())["skill", "z"], out["skill", "z"])  # z reads no axis
    True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.transforms import TensorDictPrimer

from dexhier import keys
from dexhier.modules.depth_encoder import DepthEncoder, DepthEncoderConfig
from dexhier.modules.history import last_steps
from dexhier.modules.networks import build_mlp, check_activation, check_widths
from dexhier.modules.recurrent import make_window_primer, next_key, push_window, read_window
from dexhier.modules.transformer import SequenceEncoder

_DEPTH_WINDOW = keys.history_key(keys.DEPTH_EMBEDDING)


@dataclass
class StudentConfig:
    """Student skill sizes.

    Args:
        num_joints: joints of the hand (16).
        history_steps: sequence length T (30).
        latent_dim: width of the predicted z (must equal the teacher's, 8).
        depth: the depth CNN layout (its last channel count is the embedding width, 32).
        d_model, num_heads, num_layers, ff_dim: transformer sizes.
        head_hidden: hidden widths of the action head MLP (over [encoding, axis]).
        latent_hidden: hidden widths of the z head MLP (over the encoding).
        activation: head activation name.
    """

    num_joints: int = 16
    history_steps: int = 30
    latent_dim: int = 8
    depth: DepthEncoderConfig = field(default_factory=DepthEncoderConfig)
    d_model: int = 64
    num_heads: int = 4
    num_layers: int = 2
    ff_dim: int = 128
    head_hidden: tuple[int, ...] = (256, 128)
    latent_hidden: tuple[int, ...] = (128,)
    activation: str = "elu"

    def __post_init__(self):
        for name in ("num_joints", "history_steps", "latent_dim", "d_model", "num_heads", "num_layers", "ff_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"StudentConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.d_model % self.num_heads:
            raise ValueError(
                f"StudentConfig.d_model={self.d_model} must be divisible by num_heads={self.num_heads}"
            )
        check_widths(self.head_hidden, field="StudentConfig.head_hidden")
        check_widths(self.latent_hidden, field="StudentConfig.latent_hidden")
        check_activation(self.activation, field="StudentConfig.activation")

    @property
    def step_dim(self) -> int:
        """Per-step token width: θ + previous targets + depth embedding (64)."""
        return 2 * self.num_joints + self.depth.embedding_dim


def history_bytes(num_worlds: int, config: StudentConfig, *, bytes_per_float: int = 4) -> int:
    """Bytes of the student's per-step history (θ, targets, embeddings) for ``num_worlds``."""
    return num_worlds * config.history_steps * config.step_dim * bytes_per_float


def _refuse_axis_conditioned_encoder(state_dict, prefix, *_):
    # a student whose encoder read the axis: its z depends on the command, so no weights carry over
    if f"{prefix}encoder.context.weight" in state_dict:
        raise ValueError("this student state_dict has an axis-conditioned encoder (encoder.context) and one "
                         "head for action and z; StudentSkill encodes without the axis and has latent_head and "
                         "action_head: distil a new student (experiments/distill_skill.py)")  # fmt: skip


class StudentSkill(TensorDictModuleBase):
    """Depth + proprioception student; see the module docstring for keys, shapes and memory.

    * :meth:`latent`: ``latent_in_keys`` (joint histories, depth, the embedding window) →
      ``latent_out_keys`` (``("skill", "z")``, ``("skill", "encoding")``, the embedding and its
      next window).
    * :meth:`act`: ``act_in_keys`` (``("skill", "encoding")``, ``"rot_axis"``) →
      ``("skill", "action")``.

    Args:
        config: a :class:`StudentConfig`.
    """

    def __init__(self, config: StudentConfig):
        super().__init__()
        self.config = config
        self.latent_in_keys = [keys.history_key(keys.JOINT_POS), keys.history_key(keys.JOINT_TARGET), keys.DEPTH,
                               _DEPTH_WINDOW]  # fmt: skip
        self.latent_out_keys = [keys.SKILL_Z, keys.SKILL_ENCODING, keys.DEPTH_EMBEDDING, next_key(_DEPTH_WINDOW)]
        self.act_in_keys, self.act_out_keys = [keys.SKILL_ENCODING, keys.ROT_AXIS], [keys.SKILL_ACTION]
        self.in_keys = [*self.latent_in_keys, keys.ROT_AXIS]
        self.out_keys = [*self.act_out_keys, *self.latent_out_keys]
        self.depth_encoder = DepthEncoder(config.depth)
        self.encoder = SequenceEncoder(
            in_dim=config.step_dim, max_steps=config.history_steps, d_model=config.d_model,
            num_heads=config.num_heads, num_layers=config.num_layers, ff_dim=config.ff_dim,
        )  # fmt: skip
        self.latent_head = build_mlp(config.d_model, config.latent_hidden, config.latent_dim,
                                     activation=config.activation, final_activation="tanh")  # fmt: skip
        self.action_head = build_mlp(config.d_model + 3, config.head_hidden, config.num_joints,
                                     activation=config.activation)  # fmt: skip
        self._register_load_state_dict_pre_hook(_refuse_axis_conditioned_encoder)

    def encode(self, joint_pos_hist, joint_target_hist, depth_window) -> torch.Tensor:
        """Tensor-level encoder: the axis-free encoding [B, d_model] of full windows."""
        steps = self.config.history_steps
        seq = torch.cat(
            [last_steps(joint_pos_hist, steps), last_steps(joint_target_hist, steps), depth_window], -1
        )
        return self.encoder(seq)

    def latent(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Embeds the current depth frame, encodes the history and writes z (no ``"rot_axis"`` read)."""
        embedding = self.depth_encoder(tensordict.get(keys.DEPTH))
        past = read_window(tensordict, _DEPTH_WINDOW, embedding, self.config.history_steps)
        window = push_window(past, embedding)
        encoding = self.encode(
            tensordict.get(keys.history_key(keys.JOINT_POS)), tensordict.get(keys.history_key(keys.JOINT_TARGET)), window
        )
        tensordict.set(keys.SKILL_ENCODING, encoding)
        tensordict.set(keys.SKILL_Z, self.latent_head(encoding))
        tensordict.set(keys.DEPTH_EMBEDDING, embedding)
        tensordict.set(next_key(_DEPTH_WINDOW), window)
        return tensordict

    def act(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes ``("skill", "action")`` from ``("skill", "encoding")`` (see :meth:`latent`) and ``"rot_axis"``."""
        if keys.SKILL_ENCODING not in tensordict.keys(True):
            raise KeyError("StudentSkill.act reads ('skill', 'encoding'): run student.latent(td) first, or call "
                           "student(td) for both halves")  # fmt: skip
        head_in = torch.cat([tensordict.get(keys.SKILL_ENCODING), tensordict.get(keys.ROT_AXIS)], dim=-1)
        tensordict.set(keys.SKILL_ACTION, self.action_head(head_in))
        return tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.act(self.latent(tensordict))

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """Env transform that creates the zeroed ``("history", "depth_embedding")`` window."""
        return make_window_primer(
            {_DEPTH_WINDOW: (self.config.history_steps, self.config.depth.embedding_dim)}
        )
