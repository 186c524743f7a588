"""Pictures of coloured meshes: z-buffered rasters and GLB export (:mod:`.raster`), touch-code
colours and contact-sheet layout (:mod:`.sheet`). Low enough for every layer: kg draws objects
with it, synthesis poses the hand and hands the pieces over."""
