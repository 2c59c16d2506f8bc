"""Exceptions raised by jaxgrasp. Messages name the field (or file, or step) and the valid range."""

__all__ = ["JaxgraspError", "InputError", "ConfigError", "PerceptionError", "SimulationError"]


class JaxgraspError(Exception):
    """Base class of every error jaxgrasp raises on purpose."""


class InputError(JaxgraspError, ValueError):
    """A value given to jaxgrasp is out of range, non-finite, or of the wrong shape."""


class ConfigError(InputError):
    """A preset file or a command-line override is invalid (names file, field and valid range)."""


class PerceptionError(JaxgraspError, ValueError):
    """A perception step (reading, filtering, clustering, ...) cannot produce a usable cloud."""


class OutOfViewError(PerceptionError):
    """An object cluster reaches the image border: it continues out of view (an object cut off
    by the image, or the table or a background surface)."""


class SimulationError(JaxgraspError, RuntimeError):
    """The physics verification could not be set up or run."""
