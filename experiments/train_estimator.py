"""Stage 2

    python experiments/train_estimator.py                        # smoke (untrained upstream networks)
    python experiments/train_estimator.py preset=full  train the state estimator on rollouts of the planner driven by its own estimates.:planner_checkpoint=runs/train_planner/latest.pt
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
