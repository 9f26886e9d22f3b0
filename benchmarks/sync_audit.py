"""Where the training loop makes the host wait for the GPU: a count of host syncs by call site.

The benchmark lives in ``dexhier.benchmarks.sync_audit``; run this from the repository root:

    python benchmarks/sync_audit.py --device cuda --num-worlds 16384 --stage planner --depth
    python benchmarks/sync_audit.py --device cpu --num-worlds 4 --steps 2   # sanity run (no syncs on the CPU)
"""

from dexhier.benchmarks.sync_audit import main

if __name__ == "__main__":
    main()
