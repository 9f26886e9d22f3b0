# W&B sweep over the planner's PPO: wandb sweep experiments/sweeps/planner.yaml; wandb agent <id>
# Edit skill.checkpoint to your distilled student. Each run writes runs/sweeps/<sweep>/<run>;
# under the agent W&B runs online (the sweep needs every run's metric). The metric is the share
# of the last logged batch's finished episodes that reached the goal (the paper's success rate).
program: experiments/train_planner.py
method: bayes
metric: {name: episode_success, goal: maximize}
parameters:
  ppo.lr: {distribution: log_uniform_values, min: 1.0e-4, max: 1.0e-2}
  model.planner.axis_entropy_coeff: {values: [0.0, 0.003, 0.01, 0.03]}
  model.planner.residual_entropy_coeff: {values: [0.0, 1.0e-4, 1.0e-3]}
  env.success_bonus: {values: [1.0, 5.0, 10.0, 20.0]}          # lambda_s
  model.planner.residual_init_std: {values: [0.03, 0.1, 0.3]}  # residual scale
command: [python, "${program}", "preset=full", "logger=wandb", "skill.checkpoint=runs/distill_skill/seed0/latest.pt",
          "out_dir=runs/sweeps/${oc.env:WANDB_SWEEP_ID}/${oc.env:WANDB_RUN_ID}", "${args_no_hyphens}"]
