"""The one exception type that means "the user's input is bad" (CLI exit code 2)."""


class InputError(Exception):
    """Bad input: a malformed scene, a missing file, an out-of-range option.

    The message is one line that names the file or the field; the CLI prints it
    without a traceback and exits with code 2.
    """
