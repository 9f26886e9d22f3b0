# W&B sweep over the observation noise levels the planner is trained with (robustness study):
# wandb sweep experiments/sweeps/noise.yaml; wandb agent <id>. The full grid crosses sigma_r and
# sigma_p (48 runs); the paper's levels are its diagonal, (0.05, 0.005) and (0.15, 0.015).
# Edit skill.checkpoint to your distilled student; each run writes runs/sweeps/<sweep>/<run>.
program: experiments/train_planner.py
method: grid
metric: {name: success, goal: maximize}
parameters:
  env.object_rot_noise: {values: [0.0, 0.05, 0.1, 0.15]}    # sigma_r (rad)
  env.object_pos_noise: {values: [0.0, 0.005, 0.01, 0.015]} # sigma_p (m)
  seed: {values: [0, 1, 2]}
command: [python, "${program}", "preset=full", "logger=wandb", "skill.checkpoint=runs/distill_skill/seed0/latest.pt",
          "out_dir=runs/sweeps/${oc.env:WANDB_SWEEP_ID}/${oc.env:WANDB_RUN_ID}", "${args_no_hyphens}"]
