"""Failures injected into the add-on's code (a helper module the tests share)."""


class Fault(Exception):
    """The injected failure."""


def fail_on_call(n: int):
    """A replacement that lets ``n − 1`` calls through to ``original`` and fails on the nth."""

    def wrap(original):
        calls = {"count": 0}

        def replacement(*args, **kwargs):
            calls["count"] += 1
            if calls["count"] >= n:
                raise Fault(f"injected on call {calls['count']}")
            return original(*args, **kwargs)

        replacement.calls = calls
        return replacement

    return wrap
