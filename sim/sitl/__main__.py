"""`python -m sim.sitl` is `rov-vehicle`."""
from sim.sitl.main import main

raise SystemExit(main())
