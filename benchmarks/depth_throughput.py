"""Depth images/s of DexHier's surfel renderer vs. MuJoCo Warp's BVH renderer (and
mujoco.Renderer), on the real Allegro hand + object scene.

The benchmark lives in ``dexhier.benchmarks.depth_throughput``; run this from the repository root:

    python benchmarks/depth_throughput.py --device cuda
    python benchmarks/depth_throughput.py --device cpu --quick --out /tmp/depthbench   # sanity run
"""

from dexhier.benchmarks.depth_throughput import main

if __name__ == "__main__":
    main()
