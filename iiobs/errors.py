"""The one exception type iiobs raises for bad input, so callers (and the CLI) can catch it."""


class IiobsError(ValueError):
    """Bad input to iiobs: the message names the file, joint, argument or bound at fault."""
