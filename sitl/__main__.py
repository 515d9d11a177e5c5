"""`python -m sitl`: run the simulated PX4 quadrotor."""

import sys

from sitl.cli import main

sys.exit(main())
