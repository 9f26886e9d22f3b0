"""Narrow-phase settings against speed and grasp quality, each measured in one run.

The benchmark lives in ``dexhier.benchmarks.physics_variants``; run this from the repository root:

    python benchmarks/physics_variants.py --device cuda --worlds 16384
    python benchmarks/physics_variants.py --device cuda --worlds 16384 --variants default hull_round_objects
    python benchmarks/physics_variants.py --device cpu --worlds 8 --quick --variants default box_box_convex
"""

from dexhier.benchmarks.physics_variants import main

if __name__ == "__main__":
    main()
