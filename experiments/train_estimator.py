"""Stage 2: train the state estimator on rollouts of the policy driven by its own estimates:
the hierarchy's (reads the skill's z), or the from-scratch baseline's own (no z).

    python experiments/train_estimator.py                        # smoke (untrained upstream networks)
    python experiments/train_estimator.py preset=full planner_checkpoint=runs/train_planner/seed0/latest.pt
    python experiments/train_estimator.py preset=full planner_checkpoint=null \
        baseline_checkpoint=runs/train_baseline/seed0 out_dir=runs/train_estimator_baseline/seed0
"""

import hydra
from omegaconf import DictConfig

from dexhier.stages import STAGES, run_stage


@hydra.main(config_path="configs/train_estimator", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, STAGES["train_estimator"])


if __name__ == "__main__":
    main()
