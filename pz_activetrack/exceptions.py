"""Exceptions raised by pz-activetrack, each with a message that says what to do."""

from __future__ import annotations

SETUP_COMMAND = "bash scripts/setup.sh"


class ActiveTrackError(Exception):
    """Base class of the package's own errors."""


class NoRenderingDeviceError(ActiveTrackError, RuntimeError):
    """SAPIEN found no Vulkan device to render the cameras with."""

    def __init__(self, detail: str = "") -> None:
        message = (
            "SAPIEN found no Vulkan rendering device"
            + (f" ({detail})" if detail else "")
            + f". Run `{SETUP_COMMAND}` (or `make setup`): on Debian 12 it installs Mesa's "
            "lavapipe from bookworm-backports; elsewhere install a Vulkan driver (NVIDIA's "
            "driver on GPUs, Mesa >= 24.3 `mesa-vulkan-drivers` on CPU-only machines) and "
            "the Vulkan loader `libvulkan1`. Check with `python -m pz_activetrack.tools.device_check`."
        )
        super().__init__(message)
        self.detail = detail

    def __reduce__(self):  # rebuilt from its detail (not its message) when it crosses processes
        return type(self), (self.detail,)


class InvalidActionError(ActiveTrackError, ValueError):
    """An action dict or an action value does not fit the action spaces."""


class EpisodeStateError(ActiveTrackError, RuntimeError):
    """``step`` was called before ``reset`` or after the episode ended."""


class CheckpointError(ActiveTrackError, ValueError):
    """A saved model is missing, unreadable or does not fit the environment."""


class ConfigError(ActiveTrackError, ValueError):
    """A configuration value or a command-line argument is invalid."""


class UnknownOptionError(ConfigError, TypeError):
    """A keyword argument names no field of the configuration."""


class RunNotFoundError(ActiveTrackError, FileNotFoundError):
    """A run folder, model or config file that a command needs does not exist."""


class RunExistsError(ActiveTrackError, FileExistsError):
    """A command would overwrite a run that already exists."""


class OutputError(ActiveTrackError, OSError):
    """A command cannot write where it was told to (not a folder, read-only, no permission)."""
