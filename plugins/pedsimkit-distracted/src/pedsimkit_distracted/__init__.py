"""pedsimkit-distracted: the ``distracted`` pedestrian strategy, a pedsimkit plug-in.

The strategy is :class:`Distracted`; pedsimkit finds it through the entry point
``distracted = "pedsimkit_distracted.plugin"`` in this distribution's ``pedsimkit`` group.
"""

from importlib.metadata import PackageNotFoundError, version

from pedsimkit_distracted.behavior import Distracted, DistractedParams

try:
    __version__ = version("pedsimkit-distracted")
except PackageNotFoundError:  # pragma: no cover - imported from a source tree without installing
    __version__ = "0.0.0"

__all__ = ["Distracted", "DistractedParams", "__version__"]
