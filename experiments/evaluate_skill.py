"""Evaluate the rotation skills per commanded axis and object (what it measures and writes:
``dexhier.evaluation.evaluate_skill``).

    python experiments/evaluate_skill.py                  # smoke: random teacher and student, CPU
    python experiments/evaluate_skill.py preset=full      # the teacher and student of record, GPU
    python experiments/evaluate_skill.py preset=full student.checkpoint=null \\
        teacher.checkpoint=runs/train_skill_teacher/seed0/latest.pt   # one teacher run alone
"""

import hydra
from omegaconf import DictConfig

from dexhier.evaluation.evaluate_skill import run_evaluate_skill


@hydra.main(config_path="configs/evaluate_skill", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_evaluate_skill(cfg)


if __name__ == "__main__":
    main()
