"""The one part of the build that pyproject.toml cannot declare stably: the deformable soil's compiled kernel.

tracksim/physics/_terramechanics_kernel.c (terramechanics.py keeps the numpy reference it is tested against).
-ffp-contract=off: no fused multiply-adds, so the kernel rounds as its C source says on every CPU.
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("tracksim.physics._terramechanics_kernel",
                             sources=["tracksim/physics/_terramechanics_kernel.c"],
                             extra_compile_args=["-O2", "-ffp-contract=off"], optional=True)])
