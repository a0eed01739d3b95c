"""The tool's version, from the installed distribution's metadata (pyproject.toml's)."""

from importlib import metadata

try:
    __version__ = metadata.version("gradflow-codegen")
except metadata.PackageNotFoundError:  # a source tree on sys.path, never installed
    __version__ = "0+unknown"
