# The residual / feedback ablation (Fig. 6 left): wandb sweep experiments/sweeps/ablation.yaml; wandb agent <id>.
# The paper's three rows are (no residual, no feedback), (residual, no feedback) and (residual, feedback);
# the grid also runs the fourth cell (feedback without residual), which evaluate lists apart.
# 4 cells x 3 seeds = 12 runs, each in runs/sweeps/<sweep>/<run>; evaluate collates them
# (fig6.planner_runs=[runs/sweeps/<sweep>/*]; stage 2: one train_estimator run per planner run, given as
# fig6.estimator_runs). Edit skill.checkpoint to your student.
program: experiments/train_planner.py
method: grid
metric: {name: episode_success, goal: maximize}
parameters:
  model.planner.use_residual: {values: [false, true]}
  model.planner.use_skill_feedback: {values: [false, true]}
  seed: {values: [0, 1, 2]}
command: [python, "${program}", "preset=full", "logger=wandb", "skill.checkpoint=runs/distill_skill/seed0/latest.pt",
          "out_dir=runs/sweeps/${oc.env:WANDB_SWEEP_ID}/${oc.env:WANDB_RUN_ID}", "${args_no_hyphens}"]
