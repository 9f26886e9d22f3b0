"""Training throughput: collection + update frames/s beside env-only frames/s, same config.

The benchmark lives in ``dexhier.benchmarks.train_throughput``; run this from the repository root:

    python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages teacher planner
    python benchmarks/train_throughput.py --device cpu --num-worlds 4 --minibatch 16 --iterations 2   # smoke
    python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --nproc 1 2 4 8   # torchrun, per GPU
"""

from dexhier.benchmarks.train_throughput import main

if __name__ == "__main__":
    main()
