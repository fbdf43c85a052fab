"""The exception a user's mistake raises."""


class ProblemError(ValueError):
    """Bad user input: the message names the file, the key and the fault, e.g.
    ``problems/x.toml: object.vertices: polygon is self-intersecting``."""
