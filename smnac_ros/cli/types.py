"""Argument types of the ``smnac`` sub-commands: numbers checked with an actionable message."""

from __future__ import annotations

import argparse
import math

__all__ = ['finite', 'positive', 'non_negative', 'positive_int']


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


def finite(text: str) -> float:
    """Parse a finite number (the sub-command checks its range)."""
    return _float(text)


def positive(text: str) -> float:
    """Parse a number > 0."""
    value = _float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be a positive number, got {text!r}')
    return value


def non_negative(text: str) -> float:
    """Parse a number >= 0."""
    value = _float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must be a number >= 0, got {text!r}')
    return value


def positive_int(text: str) -> int:
    """Parse an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be an integer >= 1, got {text!r}')
    return value
