"""The one error a photometric file gives: what is wrong, naming the file."""

from __future__ import annotations


class PhotometryError(ValueError):
    """A photometric file that cannot be read: the message names the file and what is wrong
    (one line). ``file`` the path as given; ``reason`` the message without it."""

    def __init__(self, file: str, reason: str) -> None:
        self.file, self.reason = file, reason
        super().__init__(f"{file}: {reason}")
