"""Numbers the whole stack shares, each written once here with where it comes from.

* ``CONTROL_PERIOD`` = 1 ms [s]: the report's 1 kHz control loop, the period of the
  project's controller; the simulator publishes ``joint_states`` at that rate, and the
  gains are designed for it (``design_pd_gains(params, CONTROL_PERIOD)``).
* ``TRACKING_TOLERANCE`` = 0.05 rad: the report's criterion for Q20 (and the issue's),
  the largest tracking error q_d - q allowed on any joint over a run.
"""

from __future__ import annotations

#: Control period of the 1 kHz joint controller [s] (the report's loop rate).
CONTROL_PERIOD = 1e-3
#: Tracking criterion of the report's Q20: max |q_d - q| per joint over a run [rad].
TRACKING_TOLERANCE = 0.05
