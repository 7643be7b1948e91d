"""The command line's exit codes (docs/batch.md), and the text ``--help`` lists them with.

No bpy here: the batch parent of ``bin/shading-models`` uses this without starting Blender.
"""

import signal

EXIT_OK = 0
EXIT_FAILED = 1  # the command failed: an operator error, an object that is not there
EXIT_USAGE = 2  # argparse's own code for a bad command line
EXIT_NO_FILE = 3  # the .blend does not exist, is a folder, or cannot be opened
EXIT_SAVE = 4  # --save could not write the .blend
EXIT_SETUP = 5  # bin/shading-models only: no venv Python, no built zip, install failed
EXIT_SCHEDULER = 6  # batch --scheduler: the Dask scheduler cannot be reached (or distributed is missing)
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130: what shells report for Ctrl-C

# The signals that stop a run in order (stop.py): the process cleans up, then ends by the
# signal it got, so a shell reports 128 + N and a calling script stops too.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the command failed (an operator error: Blender's report is printed); batch: a file failed",
    EXIT_USAGE: "usage error (unknown option, bad value)",
    EXIT_NO_FILE: "the .blend file does not exist, is a folder, or cannot be opened",
    EXIT_SAVE: "--save could not write the .blend file",
    EXIT_SETUP: "bin/shading-models could not start Blender (no .venv, no built zip)",
    EXIT_SCHEDULER: "batch --scheduler: the Dask scheduler cannot be reached, or distributed is not installed",
    128 + signal.SIGHUP: "stopped by SIGHUP (the terminal closed): cleaned up, nothing half-written",
    EXIT_INTERRUPTED: "stopped by Ctrl-C (SIGINT): cleaned up, the .blend saved only if its save had begun",
    128 + signal.SIGTERM: "stopped by SIGTERM: as Ctrl-C",
    128 + signal.SIGSEGV: "Blender crashed (SIGSEGV); batch shows a worker ended by signal N as -N and its name",
}


def signal_name(signum: int) -> str:
    """``SIGTERM``; ``signal 64`` for one Python has no name for."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def stop_reason(signum: int) -> str:
    """``SIGINT (Ctrl-C)``, ``SIGTERM``."""
    return "SIGINT (Ctrl-C)" if signum == signal.SIGINT else signal_name(signum)


def describe(code: int) -> str:
    """A process's exit status as a phrase: ``exit 3``, ``killed by SIGKILL``, ``crashed (SIGSEGV)``.

    ``code`` as :mod:`subprocess` reports it: -N when the process ended by signal N.
    """
    if code >= 0:
        return f"exit {code}"
    signum = -code
    if signum in STOP_SIGNALS:
        return f"stopped by {stop_reason(signum)}"
    if signum in (signal.SIGSEGV, signal.SIGBUS, signal.SIGILL, signal.SIGFPE, signal.SIGABRT):
        return f"crashed ({signal_name(signum)})"
    return f"killed by {signal_name(signum)}"
