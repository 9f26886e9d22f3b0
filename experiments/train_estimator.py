"""Stage 2: train the state estimator on rollouts of the planner driven by its own estimates.

    python experiments/train_estimator.py                        # smoke (untrained upstream networks)
    python experiments/train_estimator.py preset=full planner_checkpoint=runs/train_planner/seed0/latest.pt
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig
from stages.estimator import build_estimator_stage
from stages.runner import run_stage


@hydra.main(config_path="configs/train_estimator", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, build_estimator_stage)


if __name__ == "__main__":
    main()
