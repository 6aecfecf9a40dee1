"""User-facing errors: each names the file, the key or line, the value and the rule broken."""

from __future__ import annotations


class ProblemError(Exception):
    """A mistake in a user's input (problem, machine or demand file, or a command-line value)."""

    def __init__(self, file: str, key: str, value: object, rule: str) -> None:
        self.file = str(file)
        self.key = key
        self.value = value
        self.rule = rule
        super().__init__(self.line())

    def line(self) -> str:
        """The one-line message shown to the user."""
        where = f"{self.file}: {self.key}" if self.key else self.file
        shown = _short(self.value)
        return f"{where} = {shown}: {self.rule}" if shown != "" else f"{where}: {self.rule}"


def _short(value: object, width: int = 60) -> str:
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= width else text[: width - 3] + "..."
