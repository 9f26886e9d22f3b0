"""dexhier.benchmarks: throughput and profiling of the envs, the depth renderer and the stages.

Each module with a ``main()`` is the body of a script of the same name in the repository's
``benchmarks/`` folder (``python benchmarks/env_throughput.py …`` from the repository root),
writing JSON to ``benchmarks/results/<benchmark>/`` (:func:`common.results_dir`). :mod:`common` holds the
timing and the result convention, :mod:`depth_setup` and :mod:`depth_baselines` the depth
benchmark's scenes and the renderers it compares against.
"""
