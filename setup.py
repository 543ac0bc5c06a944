"""The one part of the build that pyproject.toml cannot declare stably: the compiled kernels.

tracksim/physics/_terramechanics_kernel.c (the deformable soil; terramechanics.py keeps the numpy reference it is
tested against) and tracksim/physics/_terrain_layer_kernel.c (the terrain layer's period; terrain_layer.py keeps its
numpy reference). Both optional: without a compiler the numpy references run.
-ffp-contract=off: no fused multiply-adds, so the kernels round as their C source says on every CPU.
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension(f"tracksim.physics.{name}", sources=[f"tracksim/physics/{name}.c"],
                             extra_compile_args=["-O2", "-ffp-contract=off"], optional=True)
                   for name in ("_terramechanics_kernel", "_terrain_layer_kernel")])
