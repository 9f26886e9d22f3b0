"""Stage builders of the experiment scripts: each turns a stage config into ``StageParts``.

The scripts in ``experiments/`` are thin hydra entry points over :func:`runner.run_stage`.
"""
