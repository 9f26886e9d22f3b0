"""The from-scratch baseline: flat PPO on the reorientation env (goal reward plus HORA's penalties).

    python experiments/train_baseline.py                 # smoke
    python experiments/train_baseline.py preset=full
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig
from stages.baseline import build_baseline_stage
from stages.runner import run_stage


@hydra.main(config_path="configs/train_baseline", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, build_baseline_stage)


if __name__ == "__main__":
    main()
