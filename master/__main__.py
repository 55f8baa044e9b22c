"""``python -m master``: the command line (see master.cli).

The process ends with ``os._exit`` after flushing its streams: with several instances of the
pythonfmu 0.7.0 FMUs in one process, glibc still aborts now and then while the interpreter
shuts down ("corrupted double-linked list", exit code 134), after every result was written.
Measured with a plain script that loads catenary.fmu and pantograph_2mass.fmu through fmpy,
four instances of each, steps, frees them and returns normally: 7 of 50 runs aborted with the
FMUs of the earlier loader (1 of 50 with PANTOCAT_FMI_FASTPATH=0, 0 of 50 with pythonfmu's own
binary in place of the loader, 0 of 50 with the present loader), and 1 of 50 runs of a
two-instance master.cosim run with the present loader. The cause is not pinned down; possibly
related upstream: pythonfmu's PyState teardown at library unload (NTNU-IHB/PythonFMU pull 213,
"keep the PyState alive until the library is unloaded"). Every result file is closed before
this point, so skipping the interpreter's finalisation loses nothing and keeps the exit code
true.
"""

import os
import sys

from master.cli import main

code = main()
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
