"""The file that makes a folder a torch export (``policy.pt``, beside its ``config.json``),
known without torch: :mod:`pz_activetrack.policies.targets` tells a spec that names an export
from one that names a saved SB3 model, and :mod:`pz_activetrack.policies.torch_policy`
writes and reads the weights under this name.
"""

from __future__ import annotations

from pathlib import Path

TORCH_EXPORT_FILE = "policy.pt"  # the weights of a torch export (pz_activetrack.policies.torch_policy)


def is_torch_export(path: str | Path) -> bool:
    """Whether ``path`` is a torch export: a folder holding ``policy.pt``, or that file."""
    path = Path(path)
    return (path / TORCH_EXPORT_FILE).is_file() if path.is_dir() else path.name == TORCH_EXPORT_FILE
