"""Stage 0a: train the privileged rotation-skill teacher with PPO.

    python experiments/train_skill_teacher.py                       # smoke preset (CPU)
    python experiments/train_skill_teacher.py preset=full max_minutes=9     # -> runs/train_skill_teacher/seed0
    python experiments/train_skill_teacher.py preset=full resume=auto       # continues that run
"""

import hydra
from omegaconf import DictConfig

from dexhier.stages import STAGES, run_stage


@hydra.main(config_path="configs/train_skill_teacher", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, STAGES["train_skill_teacher"])


if __name__ == "__main__":
    main()
