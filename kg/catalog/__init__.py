"""The procedural catalog: the plan of objects per category and split (:mod:`.plan`), the shape
generators (:mod:`.shapes`), building it into the store (:mod:`.build`), importing and exporting
labelled meshes (:mod:`.io`) and its contact sheet (:mod:`.sheet`)."""
