"""The one kind of error the project raises that is not about a value: the machine lacks something a command needs."""


class SetupError(RuntimeError):
    """A display, OpenGL, a browser or an optional package that this machine does not have; the
    message says how to get it. The commands print it as one line, as they print a bad value."""
