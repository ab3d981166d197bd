"""The exceptions filum raises, with the command line's messages (which name the file, field
or value at fault). Catch :class:`filum.Error` for any of them."""


class Error(Exception):
    """Base class of every error filum raises."""


class InputError(Error, ValueError):
    """Bad input: an invalid argument or value, a malformed or damaged file. The command line
    exits with status 2 for these."""


class FileError(Error, OSError):
    """A file or folder that cannot be read or written (missing, a folder where a file was
    expected, no permission, a full disk)."""
