"""``python -m sim.vehicle``: see :mod:`sim.vehicle.process`."""

import sys

from sim.vehicle.process import main

sys.exit(main())
