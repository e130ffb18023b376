"""Command-line entry point ``topo-nao``.

Exit codes, enforced for every command in :func:`main`: 0 ran and met the scenario's
success criteria; 1 ran but missed them (or the scenario sets none: nothing judged);
2 invalid input (one line per problem on stderr, ``<file>: <field>: <problem>``, nothing
written); 3 aborted (diverged, interrupted, or an internal error: one line on stderr, the
traceback in the run or sweep directory's ``error.log``, what was recorded kept and
``metrics.json`` saying why). No command ends in a traceback on the terminal; set
``TOPO_NAO_TRACEBACK=1`` to also print it.
"""

from __future__ import annotations

import os
import sys
import traceback
from typing import NoReturn

from topo_nao.app.commands.arguments import build_parser
from topo_nao.app.commands.terminal import TRACEBACK_ENV, internal_error
from topo_nao.errors import (EXIT_ABORTED, EXIT_INVALID, EXIT_SUCCESS, RunAborted, ScenarioError, TopoNaoError,
                             exit_without_teardown, one_line)


def _offscreen_gl() -> None:
    """Offscreen rendering without a display: MUJOCO_GL=egl unless set (read by mujoco's import)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("MUJOCO_GL", "egl")


def _no_gl() -> None:
    """A command that shows and films nothing: MUJOCO_GL=disable unless set, so that
    mujoco's import loads no OpenGL library (GLFW: ~0.1 s of a short run's start-up)."""
    os.environ.setdefault("MUJOCO_GL", "disable")


def _dispatch(args) -> int:
    """Run the command ``args`` names (its module in ``app/commands/``); its exit code."""
    from topo_nao.app.commands import bench, nao, runs, scenarios, views

    commands = {"list": scenarios.list_builtins, "validate": scenarios.validate, "schema": scenarios.schema,
                "run": runs.run, "batch": runs.batch, "bench": bench.bench,
                "export": nao.export, "serve": nao.serve, "play": nao.play, "dry-run": nao.dry_run,
                "plot": views.plot, "render": views.render}
    command = commands.get(args.command)
    return command(args) if command is not None else 0


OUTPUT_ONLY_COMMANDS = frozenset({"list", "schema"})
"""The commands whose whole outcome is what they print: exit 0 when their reader stops early."""


def _silence_stdout() -> None:
    """Send what is still printed to stdout nowhere (its reader is gone)."""
    try:
        sys.stdout = open(os.devnull, "w")
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    """Run one command; the one place where every outcome becomes its exit code
    (module docstring). argparse's own exits (--help, bad flags) are SystemExit 0 / 2.

    A command whose output is cut (README "Exit codes") ends with 3, whichever stream its
    reader closed and whichever line met it: a listing cut while it lists ends with 0, but a
    command that cannot print its own verdict or error line (``topo-nao export BAD 2>&1 |
    head -0``) ends with 3, since nothing could say what went wrong."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        return _main(argv)
    except BrokenPipeError:  # a line on stderr (an error, a usage message) met a closed pipe
        _silence_stdout()
        try:
            sys.stderr = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_ABORTED


def _main(argv: list[str]) -> int:
    """:func:`main`, but for a message that could not be printed."""
    if argv[:1] in (["plot"], ["render"]) or (argv[:1] == ["run"] and any(a == "--video" or a.startswith("--video=")
                                                                          for a in argv)):
        _offscreen_gl()
    elif argv[:1] in (["run"], ["validate"], ["dry-run"], ["serve"]) and "--viewer" not in argv:
        _no_gl()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_SUCCESS
    from topo_nao.sim.stop_signals import stops_as_interrupt

    try:
        with stops_as_interrupt():  # SIGTERM and SIGHUP stop every command as Ctrl-C does (exit 3, results kept)
            return _dispatch(args)
    except ScenarioError as exc:
        for line in exc.problems:
            print(line, file=sys.stderr)
        return EXIT_INVALID
    except RunAborted as exc:
        print(f"topo-nao: {exc}", file=sys.stderr)
        if os.environ.get(TRACEBACK_ENV) and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        return EXIT_ABORTED
    except TopoNaoError as exc:
        print(one_line(f"topo-nao: {exc}"), file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_INVALID)
    except KeyboardInterrupt as stop:
        from topo_nao.sim.stop_signals import reason_of

        print(f"topo-nao: {reason_of(stop)}", file=sys.stderr)
        return EXIT_ABORTED
    except BrokenPipeError:  # stdout closed early (| head): nothing more to say
        _silence_stdout()
        # a listing whose reader stopped early did its job (`topo-nao list | head -1`); a
        # command whose outcome is more than its output cannot say it finished
        if args.command in OUTPUT_ONLY_COMMANDS:
            return EXIT_SUCCESS
        try:
            print(f"topo-nao {args.command}: its output was cut (the reader of stdout stopped); what it wrote "
                  "to files is kept", file=sys.stderr)
        except OSError:
            pass
        return EXIT_ABORTED
    except MemoryError:
        print("topo-nao: internal error: out of memory", file=sys.stderr)
        return EXIT_ABORTED
    except RecursionError as exc:
        internal_error(exc)
        return EXIT_ABORTED
    except RuntimeError as exc:
        if "environment variable MUJOCO_GL" in str(exc):  # mujoco's import refused the value: the user's input
            print(one_line(f"topo-nao: MUJOCO_GL: {os.environ.get('MUJOCO_GL', '')!r} is not a value MuJoCo takes; "
                           "unset it, or set egl or osmesa (offscreen), glfw (a display) or disable (no OpenGL)"),
                  file=sys.stderr)
            return EXIT_INVALID
        internal_error(exc)
        return EXIT_ABORTED
    except Exception as exc:  # noqa: BLE001 - the rule: an unexpected exception is exit 3, one line
        internal_error(exc)
        return EXIT_ABORTED


def entry() -> NoReturn:
    """The ``topo-nao`` command (and ``python -m topo_nao.app.cli``): :func:`main` on the
    process's arguments, then its exit status, without the interpreter's teardown
    (:func:`~topo_nao.errors.exit_without_teardown`). Call :func:`main` to run a command
    in a process of your own."""
    exit_without_teardown(main())


if __name__ == "__main__":
    entry()
