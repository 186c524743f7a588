# Ground-truth part labels for the YCB scans in ../shared/meshes/ycb/ (see kg/scans/ycb.py and rules.py).
#
# Made from each scan's geometry alone -- cross-section profiles, circle fits and pictures of the scan --
# and never from a model's prediction; committed before any prediction is scored against them.
#
# Per scan: category (as in the ontology's YCB table; null = an entirely new category, no labels), a
# frame, the default part, and rules tried in order on every face's centroid (first match wins; faces no
# rule claims get the default), each with a `why` saying what it captures. Required parts of the category
# the object does not have are listed under `absent` with the reason; `caveat` says what else a user of
# the labels should know (both end up in LabelledScan.note). Coordinates are metres in this frame:
#
#   kind: table -- z is the scan's +z (every scan lies or stands on the scanner's table, z up); x is the
#                  horizontal principal axis of the surface, signed by x_toward (a scan-frame direction),
#                  or x_axis when given; y = z cross x. Origin: the middle of the bounding box in x and y,
#                  the table (lowest vertex) in z, so every z below is a height above the table.
#
# Tests (rules.py): box {x|y|z: [lo, hi]}, cylinder {axis, at, r, h}, profile {axis, at, radius, offset, h}
# (distance from a tapered axis), sphere, plane, facing (face normal), not, any; null = unbounded.

scans:
  006_mustard_bottle:
    category: bottle
    note: "squeeze bottle with a flip cap"
    frame: {kind: table, x_toward: [1, 0, 0]}  # x across the wide side of the oval body
    default: body
    rules:
      - part: cap
        why: >-
          flip cap: everything above the top of the shoulder, z >= 157 mm, where the shoulder has closed to
          the cap's 40 mm skirt (the skirt, its hinge ring and the 17-24 mm nozzle on top, up to 191 mm)
        box: {z: [0.157, null]}
    caveat: "no neck (optional): the shoulder closes straight onto the cap, like the catalog's neck-less bottles"

  019_pitcher_base:
    category: pitcher
    note: "handled jug, lid removed"
    frame: {kind: table, x_toward: [1, 0, 0]}  # +x: the handle, -x: the pouring lip
    default: body
    rules:
      - part: handle
        why: >-
          loop handle on +x: what stands more than 5.5 mm outside the tapered wall (a circle fit per height:
          axis at x=-11.5 mm, y=-0.8 mm; radius 53.7 mm at z=10 mm growing to 64.6 mm at the rim), so beyond
          the rim's lip (which reaches 5.4 mm out), on the handle side and within the handle's 23 mm width:
          the whole loop up to its top bar, level with the rim
        profile: &pitcher_wall {axis: z, at: [-0.0115, -0.0008], radius: [[0.01, 0.0537], [0.10, 0.0587], [0.20, 0.0634],
                                                                           [0.22, 0.0646]], offset: [0.0055, null], h: [0.065, null]}
        box: {x: [0.0, null], y: [-0.012, 0.012]}
      - part: handle
        why: >-
          the handle's lower root and the underside of its upper root, where it blends into the wall: 1-5.5 mm
          outside it, same width, below the rim's lip (z < 203 mm)
        profile: {<<: *pitcher_wall, offset: [0.001, null], h: [0.065, 0.203]}
        box: {x: [0.0, null], y: [-0.012, 0.012]}
      - part: spout
        why: >-
          pouring lip on -x: what the rim pulls out beyond the same wall in the top 50 mm on the side
          opposite the handle
        profile: {<<: *pitcher_wall, offset: [0.003, null], h: [0.17, null]}
        box: {x: [null, -0.04]}
      - part: spout
        why: >-
          the rest of the lip: its edge and its inside, the channel between its two cheeks (|y| <= 17.5 mm,
          the lip's width) from the rim inward to 10 mm inside the wall (x <= -66 mm), top 30 mm; not the
          outside of the wall under the lip (faces turned outward, toward -x)
        box: {x: [null, -0.066], y: [-0.0175, 0.0175], z: [0.205, null]}
        not: {facing: {dir: [-1, 0, 0], min: 0.7}}
    caveat: "the scan closes the jug's open top with a surface; it is labelled body"

  021_bleach_cleanser:
    category: bottle
    note: "squeeze bottle without a moulded handle: held round its body like a bottle"
    frame: {kind: table, x_toward: [1, 0, 0]}  # x across the wide side of the flattened body
    default: body
    rules:
      - part: cap
        why: >-
          dispensing cap: the 28-31 mm cylinder above z = 229 mm, where the shoulder (still 42 mm across
          at 225-230 mm) has closed onto it
        box: {z: [0.229, null]}
    caveat: >-
      mapped to bottle, not detergent_bottle: the scan is a closed, handle-free body tapering to a
      narrower upper part under the cap, so the hand wraps the body as it does a bottle's

  022_windex_bottle:
    category: trigger_sprayer
    frame: {kind: table, x_toward: [1, 0, 0]}  # +x: where the nozzle points and the trigger hangs
    default: body
    rules:
      - part: trigger
        why: >-
          trigger: the narrow (14-19 mm) curved lever hanging in front of the collar under the front of the
          sprayer head, x >= 26 mm, from its tip at z = 215 mm up to the head's underside at z ~ 238 mm
        box: {x: [0.026, null], z: [0.2, 0.239]}
      - part: head
        why: >-
          sprayer head: the housing and nozzle above the collar, z >= 227.5 mm (the head is scanned as a
          separate piece: nothing at z = 190-205 mm joins it to the bottle)
        box: {z: [0.2275, null]}
      - part: neck
        why: >-
          the grip under the trigger: the sprayer's collar (z 205-227 mm) and the bottle's narrowed upper
          part above its front shoulder (z >= 130 mm, where the front recedes from x = 43 mm to 12 mm);
          this is what the hand wraps with the index on the trigger. The scan has no separate shroud tube:
          the gap between bottle and head shows where it would be
        box: {z: [0.13, null]}
    caveat: >-
      the sprayer head is scanned as a piece apart from the bottle; neck = the sprayer's short collar plus
      the bottle's narrowed top, the part the hand wraps under the trigger

  024_bowl:
    category: null
    note: "new: bowl; nearest shape group open_vessel"

  025_mug:
    category: mug
    frame: {kind: table, x_toward: [1, 0, 0]}  # +x: the handle
    default: body
    rules:
      - part: handle
        why: >-
          side handle on +x: what lies more than 1 mm outside the straight wall (axis x=-11.9 mm, y=0,
          radius 40.2 mm) within the handle's 18 mm width, roots included, below the flared rim (z < 72.5 mm)
        cylinder: {axis: z, at: [-0.0119, 0.0001], r: [0.0412, null], h: [0.004, 0.0725]}
        box: {x: [0.0, null], y: [-0.0095, 0.0095]}

  028_skillet_lid:
    category: null
    note: "new: pot lid with a knob; nearest layout top_buttons_low_body"

  030_fork:
    category: fork
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the tines, +x: the handle end
    default: handle
    rules:
      - part: tines
        why: >-
          the head: tines and the palm they grow from, x <= -29 mm, where the 7 mm wide neck starts to
          widen into the palm (the neck and the thick handle are the handle, as in the catalog's forks)
        box: {x: [null, -0.029]}
    caveat: "the thin neck between handle and palm is labelled handle, as in the catalog's forks"

  031_spoon:
    category: spoon
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the bowl, +x: the handle end
    default: handle
    rules:
      - part: bowl
        why: >-
          the bowl, x <= -33 mm, where the 6.5 mm wide neck has widened to about 9 mm and keeps widening
          into the 41 mm bowl (the neck belongs to the handle, as in the catalog's spoons)
        box: {x: [null, -0.033]}
    caveat: "the thin neck between handle and bowl is labelled handle, as in the catalog's spoons"

  032_knife:
    category: knife
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the blade tip, +x: the handle butt
    default: handle
    rules:
      - part: blade
        why: >-
          the blade and its thin heel, x <= 6 mm: the 18 mm tall, 5 mm thick blade narrows at x ~ -2 mm
          into a 10 mm heel that stays blade-thin (4 mm) until the handle thickens to 9-11 mm at x = 6 mm
        box: {x: [null, 0.006]}
    caveat: "no bolster (optional): nothing thicker than the handle sits between blade and handle"

  033_spatula:
    category: spatula
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the handle end with its hanging hole, +x: the head
    default: blade
    rules:
      - part: handle
        why: >-
          the moulded grip, x <= -35.5 mm: it ends in a step where the 17-19 mm thick grip drops to the
          10 mm thick neck; the neck and the flat head are the blade (the catalog's turners put the neck
          with the blade too)
        box: {x: [null, -0.0355]}
    caveat: "the neck between grip and head is labelled blade, as in the catalog's turners"

  035_power_drill:
    category: drill
    frame: {kind: table, x_axis: [1, 0, 0]}  # the scan's own axes: -x the chuck, +y the motor barrel,
    #                                          -y the battery; the drill lies on its side (z across it)
    default: handle
    rules:
      - part: chuck
        why: >-
          chuck: the 42 mm cylinder at the front of the barrel, x <= -42.5 mm, where the barrel steps out
          to the 48 mm motor housing
        box: {x: [null, -0.0425]}
      - part: trigger
        why: >-
          drill trigger: the small protrusion in front of the grip under the barrel: in front of the grip's
          front face (x = 14.5-16 mm) reaching forward to x = -10 mm, between y = 1.5 mm and 27 mm, and
          narrower than the grip (z 14-39 mm of the grip's 10-43 mm)
        box: {x: [-0.012, 0.0135], y: [0.001, 0.0275]}
      - part: body
        why: >-
          motor housing: the barrel above its flat underside at y = 35 mm (the grip runs into it from
          below), from the chuck to the rear
        box: {y: [0.0345, null]}
      - part: body
        why: >-
          the housing's underside shelf in front of the grip top, above the trigger (y 27.5-35 mm, x < 13.5 mm)
        box: {x: [null, 0.0135], y: [0.0275, null]}
      - part: battery
        why: >-
          battery pack: the 70-105 mm long block under the grip, y <= -52 mm, where the 41-47 mm grip meets
          the pack's top face
        box: {y: [null, -0.052]}

  037_scissors:
    category: scissors
    frame: {kind: table, x_toward: [0, 1, 0]}  # +x: the blade tips, -x: the rings; +y: the small ring
    default: finger_ring
    rules:
      - part: blades
        why: >-
          the two metal blades, x >= 15 mm: where the 14-15 mm thick plastic round the pivot ends and
          the 5 mm thick stacked blades begin
        box: {x: [0.015, null]}
      - part: thumb_ring
        why: >-
          thumb ring: the smaller, round ring on +y and its shank, where the two levers lie side by side
          (x < -40 mm): on the +y side of the gap between the rings and of the hole between the shanks,
          both at y = 0-3 mm
        box: {x: [null, -0.04], y: [0.001, null]}
      - part: thumb_ring
        why: >-
          the thumb lever's upper half near the pivot (x >= -40 mm, above the mid-plane z = 7.9 mm of the
          0.6-15.2 mm thick handles): up to the crease on the top face at y = 5 mm, where the finger lever
          crosses over it toward the pivot
        box: {x: [-0.04, null], y: [0.005, null], z: [0.0079, null]}
      - part: thumb_ring
        why: >-
          the thumb lever's lower half near the pivot (below the mid-plane): up to the diagonal crease on
          the underside, from the hole's end (x = -40 mm, y = 0) to the pivot (x = 0, y = -10 mm), where the
          thumb lever passes under the finger lever
        box: {x: [-0.04, null], z: [null, 0.0079]}
        plane: {point: [-0.04, 0.0, 0.0], normal: [0.25, 1.0, 0.0]}
      # default finger_ring: the larger, elongated ring on -y (room for two or three fingers) and its shank

  040_large_marker:
    category: pen
    note: "marker"
    frame: {kind: table, x_toward: [0, 1, 0]}  # +x: the front (the narrow nub), -x: the rounded back
    default: barrel
    rules:
      - part: tip
        why: >-
          the 8-9 mm nub standing 10 mm proud of the flat front face, x >= 55.5 mm: the only tip-like part
          the scan shows (whether it is the felt tip or the end of a cap cannot be told from the geometry)
        box: {x: [0.0555, null]}
      - part: grip
        why: >-
          the front 35 mm behind the tip, where the fingers pinch when writing: the flared nose behind the
          front face (x 35-55 mm, 16.6 to 18.8 mm across), the waist groove at x = 30-35 mm and 10 mm of
          barrel behind it
        box: {x: [0.02, 0.0555]}
    caveat: >-
      the front end may be a cap over the felt tip (the geometry cannot tell), so tip and grip are placed
      by the shape of the front end; no clip (optional): nothing stands out of the plain barrel

  042_adjustable_wrench:
    category: wrench
    frame: {kind: table, x_toward: [0, -1, 0]}  # +x: the jaws, -x: the handle end with its hanging hole
    default: handle
    rules:
      - part: head
        why: >-
          the head (fixed jaw, moving jaw and worm), x >= 33 mm, where the 17-18 mm wide handle starts to
          flare into the 46-59 mm head
        box: {x: [0.033, null]}

  043_phillips_screwdriver:
    category: screwdriver
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the tip, +x: the handle end
    default: handle
    rules:
      - part: shaft
        why: >-
          the 6.5 mm steel shaft and its tip, x < -7.5 mm, in front of the handle's front face (which
          swells from 15 to 29 mm within 5 mm)
        box: {x: [null, -0.0075]}

  044_flat_screwdriver:
    category: screwdriver
    frame: {kind: table, x_toward: [1, 0, 0]}  # -x: the blade tip, +x: the handle end
    default: handle
    rules:
      - part: shaft
        why: >-
          the 6.5 mm steel shaft and its flattened tip, x < -7.5 mm, in front of the handle's front face
        box: {x: [null, -0.0075]}

  048_hammer:
    category: hammer
    frame: {kind: table, x_toward: [0, 1, 0]}  # +x: the head, -x: the handle end
    default: handle
    rules:
      - part: head
        why: >-
          the head (striking face on +y, claw on -y, and the handle's end in its eye), x >= 106 mm, where
          the 31 mm handle suddenly widens to the 83 mm head
        box: {x: [0.106, null]}

  050_medium_clamp:
    category: null
    note: "new: spring clamp; nearest self_opening_pliers"

  065-a_cups:
    category: cup
    frame: {kind: table, x_toward: [1, 0, 0]}  # a body of revolution: only heights matter
    default: body
    rules:
      - part: rim
        why: >-
          the rim: the top 8 mm band of the wall, outside and inside (z >= 53 mm of 61 mm), which holds the
          flared lip (radius 23.5 mm growing to 28.5 mm)
        box: {z: [0.053, null]}
    caveat: >-
      one of a set of nesting cups; the rim's lower edge is jagged where the scan's long, thin faces
      straddle it (labels are per face and the faces are the scan's own)
