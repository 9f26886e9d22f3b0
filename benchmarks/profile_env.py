"""Where a RotationEnv control step spends its time: a torch.profiler breakdown.

The benchmark lives in ``dexhier.benchmarks.profile_env``; run this from the repository root:

    python benchmarks/profile_env.py --device cuda --worlds 16384
    python benchmarks/profile_env.py --device cuda --worlds 16384 --depth   # + the renderer's kernels
    python benchmarks/profile_env.py --device cpu --worlds 8 --steps 3     # sanity run
"""

from dexhier.benchmarks.profile_env import main

if __name__ == "__main__":
    main()
