"""Where a PPO update spends its time: a torch.profiler breakdown of ``learner.update``.

The benchmark lives in ``dexhier.benchmarks.profile_update``; run this from the repository root:

    python benchmarks/profile_update.py --device cuda --num-worlds 16384 --stage teacher
    python benchmarks/profile_update.py --device cpu --num-worlds 4 --minibatch 16   # sanity run
"""

from dexhier.benchmarks.profile_update import main

if __name__ == "__main__":
    main()
