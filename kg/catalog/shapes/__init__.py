"""Procedural shape generators: one per ontology category, built from :mod:`ccfg.kg.catalog.shapes.blocks`.

Use :func:`generate` (category, seed) -> :class:`Generated`; see :mod:`ccfg.kg.catalog.shapes.blocks` for how to
write a generator and :mod:`ccfg.kg.catalog.shapes.registry` for the checks every object passes.
"""

from ccfg.kg.catalog.shapes.registry import (
    GENERATOR_VERSION,
    Generated,
    GenerationError,
    Params,
    generate,
    generator,
    part_areas,
    registered,
)

__all__ = [
    "GENERATOR_VERSION", "Generated", "GenerationError", "Params", "generate", "generator", "part_areas",
    "registered",
]
