"""Pictures of coloured meshes, low enough for every layer: kg draws objects with it, synthesis poses the
hand and hands the pieces over. :mod:`.pieces` (uniformly coloured meshes), :mod:`.raster` (z-buffered
PNG renders), :mod:`.glb` (GLB scenes), :mod:`.sheet` (touch-code colours, legends, contact sheets)."""
