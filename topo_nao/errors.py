"""One exception hierarchy for topo-nao, and the exit codes of every command.

Messages name the bad value and the valid ones. Every error carries the exit code the
command line ends with (``exit_code``): 2 for invalid input (a file, a flag, a name, a
number, an output directory), 3 for a run or sweep that started and was aborted.

Exit codes of every topo-nao command, run and sweep worker (README "Exit codes"):
0 ran and met every success criterion; 1 ran but missed one, or nothing was judged;
2 invalid input (nothing written); 3 aborted (diverged, interrupted, internal error);
4 only from a sweep's worker process: an exception outside the run (the sweep records
the run as failed, ``error``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import NoReturn

EXIT_SUCCESS = 0
EXIT_MISSED = 1
EXIT_INVALID = 2
EXIT_ABORTED = 3
EXIT_ERROR = 4


def exit_without_teardown(code: int) -> NoReturn:
    """End this process with exit status ``code`` as ``sys.exit`` would, without the
    interpreter's teardown: the atexit callbacks run (logging, temporary folders, what the
    libraries registered) and the standard streams are flushed, then ``os._exit``. Freeing
    the modules a run has imported (about a thousand: MuJoCo, numba and LLVM, rerun and
    pyarrow) took ~0.5 s of every ``topo-nao run`` and sweep worker here, and nothing needs it
    once the command's outputs are written. While a thread other than the main one and the
    daemons still runs, the usual exit (which waits for it) is taken instead."""
    import atexit
    import os
    import sys
    import threading

    main = threading.main_thread()
    if any(t.is_alive() and not t.daemon and t is not main for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()  # noqa: SLF001 - CPython's runner of the callbacks sys.exit would run
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (topo-nao list | head), a closed stream
            pass
    os._exit(int(code))


def did_you_mean(name: object, allowed: Iterable[object]) -> str:
    """``"; did you mean NAME?"`` for a key or name that is a near miss of one allowed name (a
    typo: ``timeot`` for ``timeout``, ``holdng`` for ``holding``; difflib's ratio >= 0.8, or
    >= 0.6 for names of up to 4 characters, where one wrong letter already costs 0.25:
    ``legz`` for ``legs``), else ``""``."""
    if not isinstance(name, str):
        return ""
    import difflib

    cutoff = 0.6 if len(name) <= 4 else 0.8
    close = difflib.get_close_matches(name, [str(a) for a in allowed], n=1, cutoff=cutoff)
    return f"; did you mean {close[0]}?" if close else ""


def one_line(text: str) -> str:
    """``text`` with every character that would break or hide a line escaped
    (``\\n`` → ``\\\\n``, other control and separator characters as ``\\xNN``/``\\uNNNN``),
    so that one problem is always one line of output."""
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch.isprintable() or ch == " ":
            out.append(ch)
        elif ch in "\n\r\t":
            out.append({"\n": "\\n", "\r": "\\r", "\t": "\\t"}[ch])
        else:
            out.append(ascii(ch)[1:-1])
    return "".join(out)


class TopoNaoError(Exception):
    """Base class of every error topo-nao raises on purpose (exit code 2: invalid input)."""

    exit_code = EXIT_INVALID


class ScenarioError(TopoNaoError):
    """A scenario or sweep file is invalid.

    Attributes:
        problems: one line per problem, each ``"<file>: <field path>: <what is wrong>"``
            (control characters escaped, so a problem never spans two lines).
    """

    def __init__(self, problems: list[str]):
        self.problems = [one_line(str(p)) for p in problems]
        super().__init__("\n".join(self.problems))


class ConfigError(ScenarioError, ValueError):
    """A scenario's part built in code (``RobotConfig("a", scale=-1.0)``) with an invalid
    field: the same one-line problems, ``"RobotConfig: scale: ..."``; a ValueError too, as
    pydantic's ValidationError it stands for was."""


class ModelError(TopoNaoError):
    """A model, robot, site or path name does not exist."""


class ControllerError(TopoNaoError):
    """The controller was configured inconsistently (not a failed solve: those fall back)."""


class InputError(ScenarioError):
    """A run directory or trajectory file that cannot be read (same one-line problems)."""


class OutputError(TopoNaoError):
    """An output directory cannot be used (it is a file, cannot be created or written);
    raised before anything is written (exit 2)."""


class WriteFailed(TopoNaoError):
    """An output file checked beforehand still could not be written once its work was done
    (a full disk, a folder removed meanwhile): one line, exit 3; no half-written file kept."""

    exit_code = EXIT_ABORTED


class BatchError(TopoNaoError):
    """A sweep cannot start: its directory, backend or environment is unusable."""


class RunAborted(TopoNaoError):
    """A run or sweep that had started stopped on an unexpected error (exit 3).

    What was recorded is kept in ``out_dir``; its ``error.log`` holds the traceback and,
    for a run, ``metrics.json`` says ``status: aborted`` with the reason.

    Attributes:
        out_dir: the run or sweep directory.
        reason: one line, ``"<ExceptionType>: <message>"``.
    """

    exit_code = EXIT_ABORTED

    def __init__(self, reason: str, out_dir: Path, logged: bool = True):
        self.reason = one_line(reason)
        self.out_dir = Path(out_dir)
        where = f"traceback in {self.out_dir / 'error.log'}" if logged else f"no error.log: {self.out_dir} cannot be written"
        super().__init__(f"aborted: {self.reason} ({where})")
