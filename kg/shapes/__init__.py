"""Procedural shape generators: one per ontology category, built from :mod:`ccfg.kg.shapes.blocks`.

Use :func:`generate` (category, seed) -> :class:`Generated`; see :mod:`ccfg.kg.shapes.blocks` for how to
write a generator and :mod:`ccfg.kg.shapes.registry` for the checks every object passes.
"""

from ccfg.kg.shapes.registry import (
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
