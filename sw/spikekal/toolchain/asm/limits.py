"""What one assembly may take, checked while it is laid out (docs/assembler.md, "Limits").

Hostile or mistaken input (``.rept`` inside ``.rept`` around ``.space``, a macro that
doubles its argument at every level) would otherwise exhaust memory or time before
any error. Each bound stops the assembly at the statement that passed it, with an
error there; none is near what a program that fits the machine's RAM needs.
"""
from __future__ import annotations

# Macro expansions, .rept and .irp/.irpc blocks inside one another.
MAX_NESTING = 100
# Tokens of the statements assembled from .rept, .irp/.irpc and macro bodies, over the
# whole assembly (each costs about 10 us: the bound is reached in seconds).
MAX_EXPANDED_TOKENS = 1 << 20
# Characters of source text that macro and .irp substitution produce.
MAX_EXPANDED_TEXT = 1 << 22
# A .equ evaluated through others not yet defined where it was set, in a chain.
MAX_SYMBOL_CHAIN = 100
# Errors one assembly reports before it stops (a file that is not assembly at all would
# otherwise give one per line, and a suggestion for each unknown mnemonic takes ~2 ms).
MAX_ERRORS = 100


class LimitReached(Exception):
    """A bound was passed: the assembly stops here (not caught per statement), at the
    statement being assembled, or at ``where`` (file, line) when given."""

    def __init__(self, col: int, message: str, where: tuple | None = None):
        super().__init__(message)
        self.col = col
        self.message = message
        self.where = where


class Budget:
    """The work and memory one assembly has left; ``room`` bytes of sections fit."""

    def __init__(self, room: int, room_text: str):
        self.room = room
        self.room_text = room_text
        self.tokens = 0
        self.text = 0

    def statement(self, col: int, tokens: int) -> None:
        """An expanded statement of ``tokens`` tokens is assembled."""
        self.tokens += tokens
        if self.tokens > MAX_EXPANDED_TOKENS:
            raise LimitReached(col, f".rept, .irp and macro expansion reached "
                                    f"{MAX_EXPANDED_TOKENS} tokens; assembly stopped")

    def expanded(self, col: int, chars: int) -> None:
        self.text += chars
        if self.text > MAX_EXPANDED_TEXT:
            raise LimitReached(col, f"macro and .irp expansion produced more than "
                                    f"{MAX_EXPANDED_TEXT} characters; assembly stopped")

    def fits(self, col: int, total: int, section: str) -> None:
        """``total`` bytes of sections (every file's) must fit the RAM."""
        if total > self.room:
            raise LimitReached(col, f"section {section} takes the program to {total} bytes, "
                                    f"past the {self.room} bytes {self.room_text}; "
                                    "assembly stopped")
