"""The from-scratch baseline: flat PPO on the reorientation env (goal reward plus HORA's penalties).

    python experiments/train_baseline.py                 # smoke
    python experiments/train_baseline.py preset=full
"""

import hydra
from omegaconf import DictConfig

from dexhier.stages import STAGES, run_stage


@hydra.main(config_path="configs/train_baseline", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_stage(cfg, STAGES["train_baseline"])


if __name__ == "__main__":
    main()
