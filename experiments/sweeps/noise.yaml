# W&B sweep over the observation noise levels the planner is trained with (robustness study).
program: experiments/train_planner.py
method: grid
metric: {name: success, goal: maximize}
parameters:
  env.object_rot_noise: {values: [0.0, 0.05, 0.1, 0.15]}    # sigma_r (rad)
  env.object_pos_noise: {values: [0.0, 0.005, 0.01, 0.015]} # sigma_p (m)
  seed: {values: [0, 1, 2]}
command: [python, "${program}", "preset=full", "logger=wandb", "${args_no_hyphens}"]
