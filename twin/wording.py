"""Counts in messages: "1 packet", "2 packets", "1 retry", "3 retries".

Every user-visible phrase "N <noun>s" goes through :func:`count`, so a count of one reads as
English ("applied to 1 lamp", not "1 lamps"). In twin so that both packages can use it
(twin imports nothing from rig).
"""

from __future__ import annotations


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun in the number it needs: ``noun`` for exactly one, else ``plural``
    (default ``noun + "s"``; give it for irregular ones: "retry", "retries")."""
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"


__all__ = ["count"]
