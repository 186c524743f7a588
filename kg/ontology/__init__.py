"""The grasp ontology: categories, parts and touch codes, grasp types, similarity groups.

:mod:`.model` holds the typed ontology and its rules (re-exported here), :mod:`.doc` renders
``docs/ontology.md`` and :mod:`.sync` upserts the ontology into the SQL store.
"""

from ccfg.kg.ontology.model import *  # noqa: F403
from ccfg.kg.ontology.model import __all__ as __all__
