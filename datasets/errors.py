"""The one exception type that bad input raises anywhere in leakbench.

`benchmark/__main__.py` turns it into the one-line message ``error: KEY=VALUE: why`` and exit
status 2, before any file is written.
"""


class ConfigError(ValueError):
    """Bad input, named by its key and value.

    Parameters
    ----------
    key : str
        The dotted config key (or file and column) at fault, e.g. ``fault.coefficient``.
    value : object
        The offending value, shown with ``repr`` unless it is a plain string.
    why : str
        What is wrong, e.g. ``must be >= 0``.
    """

    def __init__(self, key, value, why):
        self.key, self.value, self.why = key, value, why
        shown = value if isinstance(value, str) else repr(value)
        super().__init__(f"{key}={shown}: {why}")
