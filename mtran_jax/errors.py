"""The one exception type users see: a clear one-line message, no traceback."""


class MtranError(Exception):
    """Bad input (configuration, settings, options, checkpoint): one line, names where."""


class ConfigurationError(MtranError):
    """An impossible or malformed module configuration."""
