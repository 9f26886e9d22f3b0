"""Control steps/s of RotationEnv against raw physics of the same model, in one run.

The benchmark lives in ``dexhier.benchmarks.env_throughput``; run this from the repository root:

    python benchmarks/env_throughput.py --device cuda --worlds 1024 4096 16384
    python benchmarks/env_throughput.py --device cpu --worlds 8 --quick
"""

from dexhier.benchmarks.env_throughput import main

if __name__ == "__main__":
    main()
