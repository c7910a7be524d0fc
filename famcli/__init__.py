"""famcli: scene-familiarity visual homing on real imagery.

After G.J.J. van Dalen, *Visual Homing for Micro Aerial Vehicles using Scene
Familiarity — An Insect-Inspired Approach*, MSc thesis, Delft University of
Technology, 2016 (section, equation, table and figure numbers in famcli refer to
its article, chapter 2), and Baddeley, Graham, Husbands & Philippides, *A model
of ant route navigation driven by scene familiarity*, PLoS Comput. Biol. 8(1),
2012.
"""

__version__ = "0.1.0"

from famcli.infra.errors import FamcliError

__all__ = ["__version__", "FamcliError"]
