"""The one base class of mistakes a user can make: the CLI prints their message and exits 2."""


class UserError(Exception):
    """A mistake in what the user asked for or gave; its message is all the user needs."""
