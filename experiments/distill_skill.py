"""Stage 0b: distil the teacher skill into the depth student (DAgger on the student's rollouts).

    python experiments/distill_skill.py                        # smoke (untrained upstream networks)
    python experiments/distill_skill.py preset=full teacher.checkpoint=runs/train_skill_teacher/seed0/latest.pt
"""

import hydra
from omegaconf import DictConfig

from dexhier.stages import STAGES, run_stage


@hydra.main(config_path="configs/distill_skill", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, STAGES["distill_skill"])


if __name__ == "__main__":
    main()
