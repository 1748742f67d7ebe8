"""The ``pfscreen`` program's entry point: SIGTERM is handled from the first moment.

Importing ``pfscreen`` takes about half a second (numpy, numba); a SIGTERM in that time
would otherwise kill the process with -15 instead of the documented exit 130. This module
imports nothing heavy before installing the handler.
"""

import os
import signal
import sys


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main():
    signal.signal(signal.SIGTERM, _interrupt)
    for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(k, "1")       # parallel by processes: one BLAS thread each (run/threads.py)
    try:
        from pfscreen.cli.main import main as cli
    except KeyboardInterrupt:
        sys.stderr.write("pfscreen: interrupted\n")
        sys.stderr.flush()
        os._exit(130)
    cli()


if __name__ == "__main__":
    main()
