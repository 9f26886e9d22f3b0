"""dexhier.evaluation: the evaluation of trained stages and the paper's figures.

The apps: :mod:`evaluate` (the hierarchy, the heuristic planner and the baseline from the noisy
and the estimated state, the sweeps, the rollout video, the paper's figures) and
:mod:`evaluate_skill` (the rotation skills per axis and object). Their pieces: the policies
compared (:mod:`contenders`), the episodes and their figures (:mod:`episodes`), the tables
(:mod:`tables`), the robustness sweeps (:mod:`sweeps`), the paper's numbers and Table I
(:mod:`paper`), Fig. 3 (:mod:`fig3`) and Fig. 6 (:mod:`fig6`), run folders (:mod:`runs`), plots
(:mod:`plots`), the rollout video (:mod:`video`) and the skill figures (:mod:`skill_eval`).
"""
