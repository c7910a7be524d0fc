"""famcli: scene-familiarity visual homing on real imagery.

After van Dalen (2016), *Visual Homing for Micro Aerial Vehicles using Scene
Familiarity*, TU Delft, and Baddeley et al. (2012).
"""

__version__ = "0.1.0"

from famcli.errors import FamcliError

__all__ = ["__version__", "FamcliError"]
