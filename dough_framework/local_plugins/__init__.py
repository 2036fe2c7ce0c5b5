"""The local plugin folder as a package: each `<stem>.py` in it is importable as
`dough_framework.local_plugins.<stem>`.

The package's search path is the folder ``DOUGH_PLUGIN_DIR`` names, read when this
package is first imported. A sweep worker (a loky process, a Ray worker on this
machine) inherits the variable, so when it unpickles a job that refers to what a local
plugin registered (its params dataclass in Hydra's ConfigStore, its factory) the import
finds the same file; no plugin object is pickled by value.
"""

from __future__ import annotations

import os
from pathlib import Path

__path__ = [os.environ["DOUGH_PLUGIN_DIR"]] if os.environ.get("DOUGH_PLUGIN_DIR") else []


def module_name(path: Path) -> str:
    """The importable name of the plugin file ``path`` (its folder joins the search path)."""
    folder = str(path.resolve().parent)
    if folder not in __path__:
        __path__.insert(0, folder)
    return f"{__name__}.{path.stem}"
