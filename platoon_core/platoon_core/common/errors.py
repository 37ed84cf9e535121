"""The one error of bad input: a CLI turns it into exit 2 with a message naming the argument and what is allowed."""

from __future__ import annotations


class ParameterError(ValueError):
    """An invalid parameter; the message names it and its allowed range."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"{name}: {message}")
        self.name = name
        self.reason = message  # without the name, for a CLI that names the argument itself
