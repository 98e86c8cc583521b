"""The core's benchmarks: each figure a ratio to a baseline measured in the same process.

The evaluation loop and a sweep's workers (:mod:`.loop`), the protocol against its
bare-physics floor (:mod:`.protocol`), the wheeled world against the kinematic one
(:mod:`.wheeled`) and a sweep on a Ray cluster against the local pool (:mod:`.ray_cluster`);
all run as ``decentral bench NAME``. The modules behind ``decentral.benchmarks`` entry points
import their heavy dependencies when called: the CLI loads them to build its help.
"""
