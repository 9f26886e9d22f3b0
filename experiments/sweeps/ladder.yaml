# The planner's input ladder (Fig. 6 right): wandb sweep experiments/sweeps/ladder.yaml; wandb agent <id>.
# Each rung adds inputs to the one before (dexhier.modules.planner_inputs); proprioception, the top,
# is the paper's final model. 5 rungs x 3 seeds = 15 runs, each in runs/sweeps/<sweep>/<run>;
# evaluate collates them (fig6.planner_runs=[runs/sweeps/<sweep>/*]). Edit skill.checkpoint to your student.
program: experiments/train_planner.py
method: grid
metric: {name: episode_success, goal: maximize}   # share of the last batch's finished episodes that reached the goal
parameters:
  model.planner.inputs: {values: [quat_diff, position, history, plan_actions, proprioception]}
  seed: {values: [0, 1, 2]}
command: [python, "${program}", "preset=full", "logger=wandb", "skill.checkpoint=runs/distill_skill/seed0/latest.pt",
          "out_dir=runs/sweeps/${oc.env:WANDB_SWEEP_ID}/${oc.env:WANDB_RUN_ID}", "${args_no_hyphens}"]
