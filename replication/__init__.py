"""Reference replication of Takahashi, Shimada and Asada, "View Estimation Learning based on Value System" (FUZZ-IEEE 2009).

The modules mirror the paper:

- :mod:`replication.sim` -- the humanoid simulator of Sec. III-A (dm_control composer);
- :mod:`replication.perception` -- "simple color image processing" (Sec. III-A);
- :mod:`replication.value` -- state values learned by TD, eqs. (1)-(4), Sec. II-B and III-B;
- :mod:`replication.view` -- view estimation by the TD error, eqs. (5)-(9), Sec. II-C to II-E;
- :mod:`replication.runs`, :mod:`replication.metrics`, :mod:`replication.baselines`, :mod:`replication.sweeps` --
  the triangle test, baselines and sweeps of Sec. III-B, Figs. 7-8;
- :mod:`replication.report` -- tables, figures and provenance assembled into ``reports/index.html``;
- :mod:`replication.archive`, :mod:`replication.verify` -- this version's archived results, and the check that a
  build reproduces them.
"""

import os

# Headless rendering: MuJoCo reads MUJOCO_GL when dm_control is first imported,
# so it is chosen here, before any submodule imports dm_control.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.4.0"
