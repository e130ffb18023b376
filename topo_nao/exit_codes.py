"""The exit codes of every topo-nao command, run and sweep worker (one home; README
"Exit codes").

0 ran and met every success criterion; 1 ran but missed one, or nothing was judged;
2 invalid input (nothing written); 3 aborted (diverged, interrupted, internal error);
4 only from a sweep's worker process: an exception outside the run (the sweep records
the run as failed, ``error``).
"""

from __future__ import annotations

EXIT_SUCCESS = 0
EXIT_MISSED = 1
EXIT_INVALID = 2
EXIT_ABORTED = 3
EXIT_ERROR = 4
