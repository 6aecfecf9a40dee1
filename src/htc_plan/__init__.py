"""htc_plan: motion planning for human training centrifuges."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("htc-plan")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"
