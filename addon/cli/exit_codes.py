"""The command line's exit codes (docs/batch.md), and the text ``--help`` lists them with."""

EXIT_OK = 0
EXIT_FAILED = 1  # the command failed: an operator error, an object that is not there
EXIT_USAGE = 2  # argparse's own code for a bad command line
EXIT_NO_FILE = 3  # the .blend does not exist or cannot be opened
EXIT_SAVE = 4  # --save could not write the .blend
EXIT_SETUP = 5  # bin/shading-models only: no venv Python, no built zip, install failed
EXIT_INTERRUPTED = 130  # Ctrl-C, as shells report SIGINT

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the command failed (an operator error: Blender's report is printed)",
    EXIT_USAGE: "usage error (unknown option, bad value)",
    EXIT_NO_FILE: "the .blend file does not exist or cannot be opened",
    EXIT_SAVE: "--save could not write the .blend file",
    EXIT_SETUP: "bin/shading-models could not start Blender (no .venv, no built zip)",
}
