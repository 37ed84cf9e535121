"""argparse types that check a value where it is parsed, so that argparse names the flag and exits 2."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable


def positive(kind: type[int] | type[float], allow_zero: bool = False) -> Callable[[str], float]:
    """A finite number > 0 (>= 0 with ``allow_zero``) of type ``kind``."""
    bound = ">= 0" if allow_zero else "> 0"

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError as error:
            raise argparse.ArgumentTypeError(f"must be a number {bound}, got {text!r}") from error
        if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
            raise argparse.ArgumentTypeError(f"must be a finite number {bound}, got {text!r}")
        return value

    return parse


def regex(text: str) -> str:
    """A regular expression that compiles."""
    try:
        re.compile(text)
    except re.error as error:
        raise argparse.ArgumentTypeError(f"not a regular expression ({error}): {text!r}") from error
    return text
