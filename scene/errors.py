"""The one error every layer of scene/ raises for something the user can fix."""


class GlassError(Exception):
    """Something the user can fix; the message says what."""
