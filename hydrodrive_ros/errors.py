"""Errors the user can fix (bad file, bad option): reported as one line, never a traceback."""

from __future__ import annotations


class UserError(Exception):
    """A problem with the user's input; the message names the file, line, column or option."""
