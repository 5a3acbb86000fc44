"""The command line's parsing: a parser whose errors are one line with a suggestion, and the option types
(finite numbers, seeds, optimizer names, lower bounds, output files, seed lists)."""

from __future__ import annotations

import argparse
import difflib
import math
import re
import sys
from pathlib import Path

from ..errors import MtranError


class Parser(argparse.ArgumentParser):
    """argparse whose errors are one line, with a suggestion for a misspelt option (among the options of
    the subcommand given) or the subcommand an option belongs to. No abbreviations: ``--set`` given to a
    script that has only ``--settings`` is an unknown option, not a settings file named 'KEY=VALUE'.
    A value given twice to a list option is refused, unless it was added with ``repeats=True``, and so is
    one setting given two values by ``--set``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})

    def add_argument(self, *args, repeats: bool = False, **kwargs):
        if kwargs.get("type") is float:  # every number option: nan and inf are refused where they are given
            kwargs["type"] = finite
        action = super().add_argument(*args, **kwargs)
        action.repeats = repeats
        return action

    def parse_known_args(self, args=None, namespace=None):
        self.given = list(sys.argv[1:] if args is None else args)
        self._once(self.given)
        ns, extra = super().parse_known_args(args, namespace)
        for a in self._actions:  # `--configs wheel wheel` would run or tabulate the wheel twice
            v = getattr(ns, a.dest, None)
            if a.nargs in ("+", "*") and not getattr(a, "repeats", False) and isinstance(v, list):
                twice = [x for i, x in enumerate(v) if x in v[:i]]
                if twice:
                    self.error(f"argument {'/'.join(a.option_strings) or a.dest}: {twice[0]} given twice")
        for a in self._actions:  # `--out ""` would fall back to the default folder
            if a.option_strings and getattr(ns, a.dest, None) == "" and a.dest in ("out", "resume", "genome"):
                self.error(f"argument {'/'.join(a.option_strings)}: an empty name")
        pairs = {}  # `--set k=1 --set k=2`: the later would win without a word
        for p in getattr(ns, "set", None) or []:
            k, _, v = (x.strip() for x in p.partition("="))
            if pairs.setdefault(k, v) != v:
                self.error(f"argument --set: {k} given twice ({k}={pairs[k]} and {k}={v})")
        return ns, extra

    def _once(self, given: list[str]) -> None:
        """An option given twice (``--generations 3 ... --generations 1``) is refused: the later would win
        without a word. Options that collect (``--set``) may repeat; a subcommand checks its own."""
        seen: dict[str, str] = {}
        for k, word in enumerate(given):
            if word == "--":
                break
            action = self._option_string_actions.get(word.split("=", 1)[0])
            if action is None or isinstance(action, argparse._AppendAction | argparse._CountAction):
                continue
            said = word if "=" in word or action.nargs == 0 or k + 1 == len(given) else f"{word} {given[k + 1]}"
            if action.dest in seen:
                self.error(f"argument {word.split('=', 1)[0]}: given twice ({seen[action.dest]} and {said})")
            seen[action.dest] = said

    def error(self, message: str):
        hint = ""
        if "unrecognized arguments:" in message:
            bad = message.split(":", 1)[1].split()[0].split("=")[0]
            opts = [o for a in self._actions for o in a.option_strings]
            subs = {
                n: p for a in self._actions if isinstance(a, argparse._SubParsersAction) for n, p in a.choices.items()
            }
            given = next((a for a in getattr(self, "given", []) if a in subs), None)
            options = {n: [o for b in p._actions for o in b.option_strings] for n, p in subs.items()}
            owners = [n for n, o in options.items() if bad in o and n != given]
            known = opts + options.get(given, sum(options.values(), []))
            longer = sorted({o for o in known if o.startswith(bad) and len(bad) > 2})
            close = difflib.get_close_matches(bad, known, 1, 0.7)
            if given and owners and bad not in options[given]:
                hint = f" ({bad} is an option of mtran {owners[0]}, not of mtran {given})"
            elif longer:  # an abbreviation: options are given in full
                hint = f" (did you mean {' or '.join(longer)}? options are not abbreviated)"
            elif close and close[0] != bad:
                hint = f" (did you mean {close[0]}?)"
        self.exit(2, f"{self.prog}: error: {message}{hint}\n")


def finite(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def seed(text: str) -> int:
    """An argparse type: one seed (an integer with |value| < 2^31, as ``ranges.check_seeds`` asks)."""
    from ..ranges import check_seeds

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    try:
        return check_seeds([value], "seed")[0]
    except MtranError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("seed: ")) from None


def optimizer_name(text: str) -> str:
    """An argparse type: ga, es or evosax:NAME (``run.optimizer``'s rule)."""
    from ..settings import defaults, override

    try:
        return override(defaults(), {"run.optimizer": text})["run"]["optimizer"]
    except MtranError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("setting run.optimizer: ")) from None


def at_least(low: int):
    """An argparse type: an integer of at least ``low`` (a bad value is the parser's one-line error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value

    return parse


def file_error(e: OSError) -> str:
    """A file the user named that cannot be made, read or written (an --out on a file, a missing
    folder, no permission, a full disk): one line naming it."""
    if isinstance(e, FileExistsError):  # mkdir(exist_ok=True) on a file
        return f"{str(e.filename)[:200]}: a file, not a folder"
    return f"{str(e.filename)[:200]}: {e.strerror or e}"


def output_file(path: str | Path, option: str = "--out") -> Path:
    """An output file's path, its folders made (as for every --out folder); one line where they cannot be."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MtranError(f"{option} {file_error(e)}") from None
    return path


def parse_seeds(text: str) -> list[int]:
    """``--seeds`` text (0-9, 1,3,5, -2--1) as a list of distinct seeds; bad text is one line."""
    from .. import ranges as S

    where, out = f"--seeds {text!r}", []
    for part in text.split(","):
        if m := re.fullmatch(r"\s*(-?\d+)\s*-\s*(-?\d+)\s*", part):
            a, b = int(m[1]), int(m[2])
            if b < a:
                raise MtranError(f"{where}: the range {a}-{b} is empty (write {b}-{a})")
            if b - a >= S.MAX_SEEDS:
                S.check_seeds(range(a, b + 1), where)  # names the count; the range is never listed
            out += range(a, b + 1)
            if len(out) > S.MAX_SEEDS:
                break  # check_seeds names the count
        elif re.fullmatch(r"\s*-?\d+\s*", part):
            out.append(int(part))
        else:
            raise MtranError(f"{where}: expected a list like 0-9 or 1,3,5")
    return S.check_seeds(out, where)
