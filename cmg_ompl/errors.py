"""The exception a user's mistake raises."""


class ProblemError(ValueError):
    """Bad user input: the message names the file, the key and the fault, e.g.
    ``problems/x.toml: object.vertices: polygon is self-intersecting``."""


class ProblemWarning(UserWarning):
    """A task file that is valid but probably not what its author meant; the message names the file and the key."""
