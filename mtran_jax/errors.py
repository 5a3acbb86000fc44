"""The one exception type users see: a clear one-line message, no traceback."""


class MtranError(Exception):
    """Bad input (configuration, settings, options, checkpoint): one line, names where."""


class WriteError(MtranError):
    """A run's file or checkpoint that could not be written (a full disk, a read-only folder): the run
    adds where it stopped and which checkpoint a resume will use."""


class ConfigurationError(MtranError):
    """An impossible or malformed module configuration."""
