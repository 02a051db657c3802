"""Exceptions raised by scod-bench library code (the CLI turns them into messages)."""


class ScodError(Exception):
    """Base class: a problem the user can fix; the message names the fix."""


class CatalogueError(ScodError):
    """An unknown or inconsistent catalogue id (scene family, palette, object set...)."""


class ConfigError(ScodError):
    """An invalid configuration value (field of view, resolution, DOF name...)."""


class RendererUnavailable(ScodError):
    """SAPIEN cannot find a Vulkan device to render with."""


class SamplingError(ScodError):
    """A sampler could not satisfy its constraints within its attempt budget."""


class OutcomeRejected(SamplingError):
    """An attempt's world states already rule out the outcome a stratified split wants."""
