"""Reference replication of Takahashi, Shimada and Asada, "View Estimation Learning based on Value System" (FUZZ-IEEE 2009).

The modules mirror the paper:

- :mod:`replication.sim` -- the humanoid simulator of Sec. III-A (dm_control composer);
- :mod:`replication.model.perception` -- "simple color image processing" (Sec. III-A);
- :mod:`replication.model.value` -- state values learned by TD, eqs. (1)-(4), Sec. II-B and III-B;
- :mod:`replication.model.view` -- view estimation by the TD error, eqs. (5)-(9), Sec. II-C to II-E;
- :mod:`replication.experiments.runs`, :mod:`replication.experiments.metrics`, :mod:`replication.experiments.baselines`, :mod:`replication.experiments.sweeps` --
  the triangle test, baselines and sweeps of Sec. III-B, Figs. 7-8;
- :mod:`replication.report.page` -- tables, figures and provenance assembled into ``reports/index.html``;
- :mod:`replication.archive.store`, :mod:`replication.archive.verify` -- this version's archived results, and the check that a
  build reproduces them.
"""

import os

from replication import cpu

# Headless rendering: MuJoCo reads MUJOCO_GL when dm_control is first imported,
# so it is chosen here, before any submodule imports dm_control.
os.environ.setdefault("MUJOCO_GL", "egl")
# The arithmetic pins (one BLAS kernel, numpy's baseline loops, a generic JIT target, one libm variant, one
# llvmpipe target), set before any submodule imports numpy: see replication/cpu.py.
cpu.apply()

__version__ = "0.8.0"
