"""Evaluate the hierarchy, the heuristic planner and the baseline; the sweeps, the rollout video and
the paper's figures (what it writes: ``dexhier.evaluation.evaluate``).

    python experiments/evaluate.py                                          # smoke (untrained)
    python experiments/evaluate.py preset=full \
        'planner_checkpoint=[runs/train_planner/seed0,runs/train_planner/seed1,runs/train_planner/seed2]' \
        'estimator_checkpoint=[runs/train_estimator/seed0,runs/train_estimator/seed1,runs/train_estimator/seed2]' \
        'baseline_checkpoint=[runs/train_baseline/seed0,runs/train_baseline/seed1]' \
        'baseline_estimator_checkpoint=[runs/train_estimator_baseline/seed0,runs/train_estimator_baseline/seed1]' \
        'training_curves.hierarchy=[runs/train_planner/*]' 'training_curves.baseline=[runs/train_baseline/*]' \
        'fig6.planner_runs=[runs/sweeps/<ablation>/*,runs/sweeps/<ladder>/*]' 'fig6.estimator_runs=[runs/fig6_estimators/*]'
"""

import hydra
from omegaconf import DictConfig

from dexhier.evaluation.evaluate import run_evaluate


@hydra.main(config_path="configs/evaluate", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_evaluate(cfg)


if __name__ == "__main__":
    main()
