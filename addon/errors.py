"""The one error type of the add-on: a problem the user can fix."""


class BakeError(Exception):
    """A problem the user can fix; its message is shown as is in the report."""
