"""A batch worker is born with the stop signals blocked (``stop.held``), so a Ctrl-C passed
on while its Python starts waits for it, where it raised KeyboardInterrupt there (exit 1)."""

import json
import signal
import subprocess
import sys

from addon.cli import stop
from addon.cli.exit_codes import STOP_SIGNALS

CHILD = "import json, signal; print(json.dumps(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, []))))"


def blocked_in_child() -> set[int]:
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True)
    return set(json.loads(done.stdout))


def test_a_process_started_inside_held_is_born_with_the_stop_signals_blocked():
    with stop.held():
        inside = blocked_in_child()
    assert {int(s) for s in STOP_SIGNALS} <= inside


def test_held_gives_this_thread_its_mask_back():
    before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    with stop.held():
        assert set(STOP_SIGNALS) <= set(signal.pthread_sigmask(signal.SIG_BLOCK, []))
    assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == before
    assert not {int(s) for s in STOP_SIGNALS} & blocked_in_child(), "outside it a child is born as before"


def test_a_signal_sent_while_it_starts_waits_for_its_handler():
    """The race itself: SIGINT sent the moment the child exists reaches its handler, not
    Python's KeyboardInterrupt (the child lets it through as ``stop.install`` does)."""
    code = ("import signal, time; got = []; signal.signal(signal.SIGINT, lambda n, f: got.append(n)); "
            "time.sleep(0.3); signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT]); print('got', got)")
    with stop.held():
        child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=30)
    assert child.returncode == 0, err
    assert out.strip() == f"got [{int(signal.SIGINT)}]"
