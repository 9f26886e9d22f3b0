# W&B sweep over the observation noise levels the planner is trained with (robustness study):
# wandb sweep experiments/sweeps/noise.yaml; wandb agent <id>. Each level sets sigma_r and sigma_p
# together (experiments/configs/train_planner/noise/*.yaml), as the paper pairs them: 12 runs.
# Edit skill.checkpoint to your distilled student; each run writes runs/sweeps/<sweep>/<run>.
program: experiments/train_planner.py
method: grid
metric: {name: episode_success, goal: maximize}   # share of the last batch's finished episodes that reached the goal
parameters:
  noise: {values: [none, stage1, mid, high]}   # (sigma_r rad, sigma_p m): 0 | (0.05, 0.005) | (0.1, 0.01) | (0.15, 0.015)
  seed: {values: [0, 1, 2]}
command: [python, "${program}", "preset=full", "logger=wandb", "skill.checkpoint=runs/distill_skill/seed0/latest.pt",
          "out_dir=runs/sweeps/${oc.env:WANDB_SWEEP_ID}/${oc.env:WANDB_RUN_ID}", "${args_no_hyphens}"]
