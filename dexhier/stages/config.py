"""Typed stage configs: one frozen dataclass per stage script, whose defaults are the only ones.

A stage's config is a dataclass made of the package's own configs (``PPOConfig``,
``RotationConfig``, ``TeacherConfig``, …) plus its run keys (:class:`TrainStageConfig`).
:func:`register` stores its defaults in hydra's ConfigStore as ``<stage>_defaults``; the
stage's ``config.yaml`` lists that node first in its defaults list, so the YAML file and its
presets hold only what differs, and every key can be overridden on the command line
(``ppo.lr=1e-3``: hydra refuses a key the tree lacks). :func:`from_hydra` turns the composed
config back into the dataclass (``dexhier.config.dataclass_from``: unknown keys raise) and
refuses the keys a stage sets itself.

A section field may say, through :func:`section`, which of its keys the stage sets (``set_by``:
left out of the tree, refused when given, with the reason) and which nested sections stay out
of the tree (``open``: their defaults stay in their dataclass; they are given with hydra's
``+``, as in ``+env.depth_noise.gaussian_std=0.005``).

Example:
    >>> from dexhier.stages.teacher import TeacherStageConfig
    >>> tree = defaults_tree(TeacherStageConfig)
    >>> tree["ppo"]["lr"], tree["total_frames"], "seed" in tree["env"], "depth_noise" in tree["env"]
    (0.005, '???', False, False)
    >>> given = {**tree, "total_frames": 96, "checkpoint_every": 2}
    >>> cfg = from_hydra(TeacherStageConfig, {**given, "ppo": {"lr": 1e-3}})
    >>> cfg.ppo.lr, cfg.ppo.epochs  # the rest of the section: PPOConfig's defaults
    (0.001, 5)
    >>> from_hydra(TeacherStageConfig, {**given, "env": {"seed": 3}})
    Traceback (most recent call last):
    ...
    ValueError: env.seed is set by the stage (the top-level seed=); drop it
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from dexhier.config import dataclass_from, plain
from dexhier.training import LoopConfig

T = TypeVar("T")
MISSING = "???"  # hydra's mark of a value the stage's presets must give
RANK0_ONLY = "dexhier_rank0_only"
# hydra writes its own files (.hydra/, <script>.log) into the run folder: under torchrun, rank 0 alone
HYDRA_RUN = {"run": {"dir": "${out_dir}"}, "output_subdir": f"${{{RANK0_ONLY}:.hydra,null}}",
             "job_logging": {"handlers": {"file": {
                 "filename": f"${{{RANK0_ONLY}:${{hydra.runtime.output_dir}}/${{hydra.job.name}}.log,{os.devnull}}}"}}}}


def rank0_only(value: Any, elsewhere: Any) -> Any:
    """``value`` on rank 0 (or without torchrun), ``elsewhere`` on the other ranks: the resolver
    (``${dexhier_rank0_only:a,b}``) that keeps hydra's own files to rank 0. It reads torchrun's
    ``RANK``, as hydra composes before the process group exists."""
    return value if int(os.environ.get("RANK", "0")) == 0 else elsewhere


def section(factory: Callable[[], Any], *, set_by: Mapping[str, str] | None = None,
            open: Sequence[str] = ()) -> Any:  # fmt: skip
    """A dataclass field holding a config section (``factory()`` by default).

    Args:
        factory: builds the section's default (a dataclass type or a callable).
        set_by: dotted keys of the section that the stage sets, each with the reason (what sets
            it); they are left out of the defaults tree and refused when given.
        open: dotted keys of nested sections left out of the tree: given with ``+``.
    """
    return field(default_factory=factory, metadata={"set_by": dict(set_by or {}), "open": tuple(open)})


# -- the defaults tree ---------------------------------------------------------------------------
def defaults_tree(cls: type) -> dict:
    """The defaults of the config dataclass ``cls`` as a plain tree for hydra: lists for tuples,
    mappings for nested dataclasses, ``???`` for a field without a default (its presets give
    it), the ``set_by`` and ``open`` keys of each :func:`section` left out."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            out[f.name] = MISSING
            continue
        out[f.name] = _tree(value, dropped=(*f.metadata.get("set_by", {}), *f.metadata.get("open", ())))
    return out


def _tree(value: Any, dropped: Sequence[str] = ()) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        node = {}
        for f in dataclasses.fields(value):
            inner = [d.split(".", 1)[1] for d in dropped if d.startswith(f"{f.name}.")]
            if f.name not in dropped:
                node[f.name] = _tree(getattr(value, f.name),
                                     (*inner, *f.metadata.get("set_by", {}), *f.metadata.get("open", ())))
        return node
    if isinstance(value, Mapping):
        return {k: _tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_tree(v) for v in value]
    if value is None or isinstance(value, str | bool | int | float):
        return value
    raise TypeError(f"a config default must be plain data or a dataclass, got {type(value).__name__}: {value!r}")


def set_by_keys(cls: type, prefix: str = "") -> Iterator[tuple[str, str]]:
    """``(dotted key, reason)`` of every key the stage config ``cls`` sets itself (see :func:`section`)."""
    for f in dataclasses.fields(cls):
        for key, reason in f.metadata.get("set_by", {}).items():
            yield f"{prefix}{f.name}.{key}", reason
        if f.default_factory is not dataclasses.MISSING:  # a section: its own sections may set keys
            default = f.default_factory()
            if dataclasses.is_dataclass(default):
                yield from set_by_keys(type(default), f"{prefix}{f.name}.")


# -- from hydra ------------------------------------------------------------------------------------
def from_hydra(cls: type[T], cfg: Any) -> T:
    """The stage config ``cls`` of a composed hydra config (a ``DictConfig`` or a mapping).

    Raises:
        ValueError: a key ``cls`` lacks (naming the valid ones), or one the stage sets.
        omegaconf.MissingMandatoryValue: a required key (``???``) that no preset gave.
    """
    options = _container(cfg)
    options.pop("hydra", None)
    for key, reason in set_by_keys(cls):
        if _has(options, key):
            raise ValueError(f"{key} is set by the stage ({reason}); drop it")
    return dataclass_from(cls, options)


def _container(cfg: Any) -> dict:
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    return dict(plain(cfg))


def _has(options: Mapping, key: str) -> bool:
    node: Any = options
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True


def register(name: str, cls: type) -> None:
    """Store the defaults of ``cls`` (and the run folder of hydra's own files) as ``<name>_defaults``
    in hydra's ConfigStore, for the stage's ``config.yaml`` to list first."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver(RANK0_ONLY):
        OmegaConf.register_new_resolver(RANK0_ONLY, rank0_only)
    ConfigStore.instance().store(name=f"{name}_defaults", node={**defaults_tree(cls), "hydra": HYDRA_RUN})


def default_of(cls: type, name: str) -> Any:
    """The default of field ``name`` of dataclass ``cls`` (to share one default between two keys)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default


# -- the run keys of a training stage ---------------------------------------------------------------------
MATMUL_PRECISIONS = ("highest", "high", "medium")
LOGGERS = ("auto", "wandb", "csv", "none")
RANK_WORLDS = ("split", "each")


@dataclass(frozen=True, kw_only=True)
class TrainStageConfig(LoopConfig):
    """The top-level keys of every training stage: the loop's (:class:`LoopConfig`) and these.

    ``total_frames`` and ``checkpoint_every`` have no default: each stage's presets give them.
    """

    stage: str
    """The stage's name: names its run folder and its runs, and is recorded in each checkpoint."""
    out_dir: str = "runs/${stage}/seed${seed}"
    """Run folder, one per seed; a fresh run refuses a folder that holds a checkpoint."""
    device: str = "cpu"
    """Where the env and the networks run: "cpu" or "cuda[:k]"."""
    float32_matmul_precision: str = "highest"
    """``torch.set_float32_matmul_precision``: "highest", "high" (float32 matmuls on TF32
    tensor cores on CUDA: ~10 bits of mantissa in the products, float32 accumulation) or "medium"."""
    logger: str = "auto"
    """"auto" (W&B if installed, else CSV), "wandb", "csv" or "none"."""
    run_name: str | None = None
    """W&B / CSV run name; None: the stage's name."""
    wandb_project: str = "dexhier"
    """The W&B project of the runs."""
    rank_worlds: str = "split"
    """Under torchrun (several ranks): "split", the ranks share ``env.num_worlds`` and every
    learner's ``minibatch_size`` (each rank runs its share; the batch and the hyperparameters
    mean what they mean on one device, and a checkpoint resumes on any number of ranks), or
    "each", every rank runs ``env.num_worlds`` worlds and minibatches of ``minibatch_size``
    (the batch grows with the ranks; a checkpoint resumes on as many ranks as wrote it)."""
    dist_timeout_minutes: float = 30.0
    """Under torchrun: how long a rank waits in a collective for the others before the job
    stops with an error (a rank that hangs); it must cover rank 0's longest stretch alone
    (writing a checkpoint, a video)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rank_worlds not in RANK_WORLDS:
            raise ValueError(f"rank_worlds={self.rank_worlds!r}; choose one of {RANK_WORLDS}")
        if self.dist_timeout_minutes <= 0:
            raise ValueError(f"dist_timeout_minutes must be > 0, got {self.dist_timeout_minutes}")
        if self.float32_matmul_precision not in MATMUL_PRECISIONS:
            raise ValueError(f"float32_matmul_precision={self.float32_matmul_precision!r}; choose one of "
                             f"{MATMUL_PRECISIONS}")
        if self.logger not in LOGGERS:
            raise ValueError(f"logger={self.logger!r}; choose one of {LOGGERS}")


ENV_SET_BY = {"device": "the top-level device=", "seed": "the top-level seed="}
ENV_OPEN = ("depth_noise", "depth_renderer")


def env_section(factory: Callable[[], Any], **set_by: str) -> Any:
    """The ``env`` section of a stage: the env's config, its device and seed set by the stage's
    top-level keys, the depth noise and renderer given with ``+`` (``+env.depth_noise.…``)."""
    return section(factory, set_by={**ENV_SET_BY, **set_by}, open=ENV_OPEN)
