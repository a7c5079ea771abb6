"""guia_launcher: run a deployment manifest's services (see tools/launcher/README.md)."""

from .manifest import Manifest, ManifestError, ServiceSpec, load, param_flags
from .supervisor import Launcher

__all__ = ["Launcher", "Manifest", "ManifestError", "ServiceSpec", "load", "param_flags"]
