"""Stage 1: train the planner over the frozen skill (hierarchical PPO, noisy object state).

    python experiments/train_planner.py                                   # smoke (random skill)
    python experiments/train_planner.py preset=full skill.checkpoint=runs/distill_skill/seed0/latest.pt
"""

import hydra
from omegaconf import DictConfig

from dexhier.stages import STAGES, run_stage


@hydra.main(config_path="configs/train_planner", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, STAGES["train_planner"])


if __name__ == "__main__":
    main()
