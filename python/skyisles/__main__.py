"""``python -m skyisles ARGS``: the ``skyisles`` command (``run``, ``experiment``, ``worker``, …)
from the installed package, without a separate executable. Its workers are started as
``python -m skyisles worker …`` with this same interpreter."""

import signal
import sys

from skyisles import _skyisles

if __name__ == "__main__":
    # The command handles its signals itself (a run stops its workers and writes its
    # results); Python's KeyboardInterrupt would only add a traceback after it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.exit(_skyisles.main(sys.argv[1:], [sys.executable, "-m", "skyisles"]))
