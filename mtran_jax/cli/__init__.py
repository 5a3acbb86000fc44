"""The command line: ``mtran`` (``main``), its parser and option types, and ``script`` for the
experiment and benchmark scripts."""

from .main import main, parser
from .options import settings_help
from .parser import Parser, at_least, output_file, parse_seeds, seed
from .script import script

__all__ = ["Parser", "at_least", "main", "output_file", "parse_seeds", "parser", "script", "seed", "settings_help"]
