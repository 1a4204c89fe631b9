"""Errors that are the user's to fix: the CLI prints them in one line and exits 2."""


class UserError(Exception):
    """A mistake in the user's input (a file, a key, a value), not a bug.

    The message names the problem, e.g. ``scenario.yaml: formation[1].phi_deg: expected a
    number, got 'abc'``.
    """
