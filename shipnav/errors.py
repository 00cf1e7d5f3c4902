"""The package's exception types. The CLI turns each into one line on stderr."""

from __future__ import annotations

__all__ = ["ConfigError", "EstimatorError", "LogError", "ShipnavError", "UsageError"]


class ShipnavError(Exception):
    """Base class: a problem the user can fix, reported as one line without a traceback."""

    exit_code = 2


class ConfigError(ShipnavError):
    """A scenario or configuration value is missing, unknown, or out of range."""


class LogError(ShipnavError):
    """An MCAP log cannot be read or written as asked."""


class EstimatorError(ShipnavError):
    """An estimator cannot run on the data it was given."""


class UsageError(ShipnavError):
    """A command-line argument is invalid."""
