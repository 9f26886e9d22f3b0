# W&B sweep over the planner's PPO: wandb sweep experiments/sweeps/planner.yaml; wandb agent <id>
program: experiments/train_planner.py
method: bayes
metric: {name: success, goal: maximize}
parameters:
  ppo.lr: {distribution: log_uniform_values, min: 1.0e-4, max: 1.0e-2}
  model.planner.axis_entropy_coeff: {values: [0.0, 0.003, 0.01, 0.03]}
  model.planner.residual_entropy_coeff: {values: [0.0, 1.0e-4, 1.0e-3]}
  env.success_bonus: {values: [1.0, 5.0, 10.0, 20.0]}          # lambda_s
  model.planner.residual_init_std: {values: [0.03, 0.1, 0.3]}  # residual scale
command: [python, "${program}", "preset=full", "logger=wandb", "${args_no_hyphens}"]
