# ccfg grasp ontology: 51 tool-like categories, 9 functional grasp types, 3 similarity partitions.
#
# Reviewed data, loaded by ccfg.kg.ontology (which checks every rule) and rendered to
# docs/ontology.md by `ccfg ontology doc`. Touch codes are written as hand-part names:
# "index.distal" is one bit, "index" the finger's three segments, "palm" bit 15, and an alias below.
# size_m is the range of an object's longest bounding-box extent, in metres. interchangeable names pairs of
# parts a user could swap (pliers' two handles): the touch-code report forgives predictions that swap them.
version: 1

touch_aliases:
  wrap: [thumb.distal, thumb.middle, index, middle, ring, little, palm]
  four_fingers_palm: [index, middle, ring, little, palm]
  grip_no_index: [thumb.distal, thumb.middle, middle, ring, little, palm]
  tripod: [thumb.distal, index.distal, middle.distal]
  hook: [thumb.distal, index, middle, ring.middle, ring.proximal]

grasp_types:
  hammer:
    opposition: palm
    summary: power wrap; the whole hand closes round a handle and moves the tool as one
    finger_groups:
      - {fingers: [thumb, index, middle, ring, little], action: "wrap the handle together, closing it against the palm"}
  electric_shaver:
    opposition: palm
    summary: thumb works a switch on the handle while four fingers hold it
    finger_groups:
      - {fingers: [thumb], action: "presses or slides the switch on the top face of the handle"}
      - {fingers: [index, middle, ring, little], action: "wrap the handle against the palm"}
  drill:
    opposition: palm
    summary: pistol grip; index pulls a trigger in front of the grip
    finger_groups:
      - {fingers: [thumb], action: "wraps over the top of the grip"}
      - {fingers: [index], action: "pulls the trigger back toward the palm"}
      - {fingers: [middle, ring, little], action: "wrap the grip below the trigger"}
  lotion_pump:
    opposition: palm
    summary: drill's grouping, but the index presses down on a top actuator
    finger_groups:
      - {fingers: [thumb], action: "opposes the fingers from the side of the body"}
      - {fingers: [index], action: "presses the actuator on top downward"}
      - {fingers: [middle, ring, little], action: "wrap the body against the palm"}
  mug:
    opposition: palm
    summary: handle hook; fingers curl through a side handle, thumb locks it from above
    finger_groups:
      - {fingers: [thumb], action: "rests on top of the handle and locks it"}
      - {fingers: [index, middle, ring], action: "curl through and round the handle and lift"}
      - {fingers: [little], action: "tucks under the handle or rests on the body"}
  mouse:
    opposition: pad
    summary: palm over the top; thumb and ring/little hold the sides, index and middle press
    finger_groups:
      - {fingers: [thumb, ring, little], action: "pinch the sides between their pads"}
      - {fingers: [index], action: "presses the front-left button or surface"}
      - {fingers: [middle], action: "presses the front-right button or surface"}
  pen:
    opposition: pad
    summary: tripod precision pinch near the working end of a slender shaft
    finger_groups:
      - {fingers: [thumb, index, middle], action: "pinch the shaft between their pads and steer the tip"}
      - {fingers: [ring, little], action: "curl away, off the object"}
  scissors:
    opposition: pad
    summary: two handles on a pivot, opened and closed actively by thumb against fingers
    finger_groups:
      - {fingers: [thumb], action: "drives one handle, opening and closing it"}
      - {fingers: [index, middle], action: "hold and drive the other handle against the thumb"}
      - {fingers: [ring, little], action: "curl under the other handle and steady it"}
  key:
    opposition: side
    summary: lateral pinch; thumb pad presses a flat head against the side of the index
    finger_groups:
      - {fingers: [thumb], action: "presses the flat head with its pad"}
      - {fingers: [index], action: "offers the radial side of its middle segment"}
      - {fingers: [middle, ring, little], action: "curl into the palm, off the object"}

shape_groups:
  handle_head: a handle with a compact heavy head across or at its end
  slender_rod: a thin straight rod, held along its length
  blade_handle: a flat blade or working edge in line with a handle
  scoop_handle: a concave or pronged head at the end of a handle
  bottle: an upright body of revolution with a narrow top
  open_vessel: an upright open vessel without a handle
  handled_vessel: a vessel with a handle on its side
  pistol: a grip below a barrel or body, at an angle
  compact_box: a palm-sized rounded box
  cylinder_grip: a stubby hand-filling cylinder
  flat_slab: a thin flat slab or plate
  pivot_levers: two long levers or arms that meet at a pivot or joint

layout_groups:
  thumb_switch_mid_handle: a switch or buttons mid-handle on the face under the thumb
  thumb_slider_top_edge: a slider or lock on the top edge of a palm-held body
  trigger_below_barrel: a trigger in front of a grip, under a barrel
  trigger_below_nozzle: a trigger or button on the front of a grip, under a nozzle or head
  top_actuator: an actuator on top of a body held in the hand
  transverse_head: a handle with a head across its far end
  working_face_head: a handle whose far end carries a working face turned sideways
  collinear_working_end: a working end in line with the handle
  wide_pan_head: a wide shallow pan or bowl on a long handle
  utensil_head: a small bowl or tines on a slender handle
  spout_opposite_handle: a vessel with a side handle opposite a spout
  side_handle: a body with a handle on one side and nothing opposite
  upright_body: an upright body held round its middle
  pinch_neck: a narrow neck held just below or behind the working end
  top_buttons_low_body: a low body pressed on top, held at its sides
  two_levers: two handles or arms on a pivot or joint, squeezed together
  pinched_head: a flat head pinched, a blade or connector sticking out

parents:
  hand_tool: tools for making, fixing and cleaning
  kitchenware: cooking and serving tools
  tableware: eating and drinking
  container: bottles and dispensers
  electronics: powered hand-held devices
  personal_care: grooming and body care
  stationery: writing, drawing and office

categories:
  # ----------------------------------------------------------------- hand tools
  hammer:
    parent: hand_tool
    split: seen
    grasp_type: hammer
    shape: handle_head
    layout: transverse_head
    size_m: [0.25, 0.40]
    parts:
      - {name: head, touch: []}
      - {name: handle, touch: [wrap]}
  axe:
    parent: hand_tool
    split: seen
    grasp_type: hammer
    shape: handle_head
    layout: transverse_head
    size_m: [0.35, 0.60]
    parts:
      - {name: head, touch: []}
      - {name: handle, touch: [wrap]}
  mallet:
    parent: hand_tool
    split: unseen
    grasp_type: hammer
    shape: handle_head
    layout: transverse_head
    size_m: [0.25, 0.36]
    parts:
      - {name: head, touch: []}
      - {name: handle, touch: [wrap]}
  wrench:
    parent: hand_tool
    split: seen
    grasp_type: hammer
    shape: handle_head
    layout: transverse_head
    size_m: [0.15, 0.30]
    parts:
      - {name: head, touch: []}
      - {name: handle, touch: [wrap]}
  screwdriver:
    parent: hand_tool
    split: seen
    grasp_type: hammer
    shape: slender_rod
    layout: collinear_working_end
    size_m: [0.15, 0.28]
    parts:
      - {name: shaft, touch: []}
      - {name: handle, touch: [wrap]}
  saw:
    parent: hand_tool
    split: seen
    grasp_type: hammer
    shape: blade_handle
    layout: collinear_working_end
    size_m: [0.30, 0.55]
    parts:
      - {name: blade, touch: []}
      - {name: handle, touch: [wrap]}
  regular_pliers:
    parent: hand_tool
    split: seen
    grasp_type: scissors
    shape: pivot_levers
    layout: two_levers
    size_m: [0.15, 0.25]
    interchangeable: [[handle_a, handle_b]]
    parts:
      - {name: jaws, touch: []}
      - {name: handle_a, touch: [thumb.distal, thumb.middle, palm]}
      - {name: handle_b, touch: [index.distal, index.middle, middle.distal, middle.middle]}
  self_opening_pliers:
    parent: hand_tool
    split: unseen
    grasp_type: hammer
    shape: pivot_levers
    layout: two_levers
    size_m: [0.12, 0.20]
    interchangeable: [[handle_a, handle_b]]
    parts:
      - {name: jaws, touch: []}
      - {name: handle_a, touch: [thumb.distal, thumb.middle, palm]}
      - {name: handle_b, touch: [index, middle, ring, little]}
      - {name: spring, touch: []}
  scissors:
    parent: hand_tool
    split: seen
    grasp_type: scissors
    shape: pivot_levers
    layout: two_levers
    size_m: [0.15, 0.25]
    interchangeable: [[thumb_ring, finger_ring]]
    parts:
      - {name: blades, touch: []}
      - {name: thumb_ring, touch: [thumb.distal, thumb.middle]}
      - {name: finger_ring, touch: [index.distal, middle.distal, middle.middle]}
  drill:
    parent: hand_tool
    split: unseen
    grasp_type: drill
    shape: pistol
    layout: trigger_below_barrel
    size_m: [0.18, 0.28]
    parts:
      - {name: chuck, touch: []}
      - {name: body, touch: []}
      - {name: handle, touch: [grip_no_index]}
      - {name: trigger, touch: [index.distal]}
      - {name: battery, touch: [], required: false}
  glue_gun:
    parent: hand_tool
    split: seen
    grasp_type: drill
    shape: pistol
    layout: trigger_below_barrel
    size_m: [0.15, 0.25]
    parts:
      - {name: nozzle, touch: []}
      - {name: body, touch: []}
      - {name: handle, touch: [grip_no_index]}
      - {name: trigger, touch: [index.distal]}
  paint_roller:
    parent: hand_tool
    split: unseen
    grasp_type: hammer
    shape: handle_head
    layout: working_face_head
    size_m: [0.25, 0.40]
    parts:
      - {name: roller, touch: []}
      - {name: frame, touch: []}
      - {name: handle, touch: [wrap]}
  utility_knife:
    parent: hand_tool
    split: seen
    grasp_type: electric_shaver
    shape: blade_handle
    layout: thumb_slider_top_edge
    size_m: [0.13, 0.19]
    parts:
      - {name: blade, touch: []}
      - {name: slider, touch: [thumb.distal]}
      - {name: body, touch: [four_fingers_palm]}
  tape_measure:
    parent: hand_tool
    split: unseen
    grasp_type: electric_shaver
    shape: compact_box
    layout: thumb_slider_top_edge
    size_m: [0.06, 0.10]
    parts:
      - {name: case, touch: [four_fingers_palm]}
      - {name: lock_button, touch: [thumb.distal]}
      - {name: tape, touch: []}
      - {name: belt_clip, touch: [], required: false}
  key:
    parent: hand_tool
    split: seen
    grasp_type: key
    shape: flat_slab
    layout: pinched_head
    size_m: [0.045, 0.08]
    parts:
      - {name: bow, touch: [thumb.distal, index.middle]}
      - {name: blade, touch: []}
  # ---------------------------------------------------------------- kitchenware
  pan:
    parent: kitchenware
    split: seen
    grasp_type: hammer
    shape: scoop_handle
    layout: wide_pan_head
    size_m: [0.35, 0.50]
    parts:
      - {name: pan, touch: []}
      - {name: handle, touch: [wrap]}
  ladle:
    parent: kitchenware
    split: seen
    grasp_type: hammer
    shape: scoop_handle
    layout: wide_pan_head
    size_m: [0.25, 0.38]
    parts:
      - {name: bowl, touch: []}
      - {name: handle, touch: [wrap]}
  knife:
    parent: kitchenware
    split: seen
    grasp_type: hammer
    shape: blade_handle
    layout: collinear_working_end
    size_m: [0.18, 0.35]
    parts:
      - {name: blade, touch: []}
      - {name: bolster, touch: [], required: false}
      - {name: handle, touch: [wrap]}
  spatula:
    parent: kitchenware
    split: unseen
    grasp_type: hammer
    shape: blade_handle
    layout: collinear_working_end
    size_m: [0.25, 0.38]
    parts:
      - {name: blade, touch: []}
      - {name: handle, touch: [wrap]}
  peeler:
    parent: kitchenware
    split: seen
    grasp_type: hammer
    shape: blade_handle
    layout: collinear_working_end
    size_m: [0.14, 0.22]
    parts:
      - {name: blade, touch: []}
      - {name: handle, touch: [wrap]}
  teapot:
    parent: kitchenware
    split: seen
    grasp_type: mug
    shape: handled_vessel
    layout: spout_opposite_handle
    size_m: [0.18, 0.28]
    parts:
      - {name: body, touch: []}
      - {name: lid, touch: []}
      - {name: spout, touch: []}
      - {name: handle, touch: [hook]}
  electric_teapot:
    parent: kitchenware
    split: unseen
    grasp_type: electric_shaver
    shape: handled_vessel
    layout: spout_opposite_handle
    size_m: [0.20, 0.28]
    parts:
      - {name: body, touch: []}
      - {name: lid, touch: []}
      - {name: spout, touch: []}
      - {name: handle, touch: [four_fingers_palm]}
      - {name: switch, touch: [thumb.distal]}
      - {name: base, touch: [], required: false}
  pitcher:
    parent: kitchenware
    split: seen
    grasp_type: mug
    shape: handled_vessel
    layout: spout_opposite_handle
    size_m: [0.18, 0.28]
    parts:
      - {name: body, touch: []}
      - {name: spout, touch: []}
      - {name: handle, touch: [hook]}
  # ------------------------------------------------------------------ tableware
  mug:
    parent: tableware
    split: seen
    grasp_type: mug
    shape: handled_vessel
    layout: side_handle
    size_m: [0.10, 0.16]
    parts:
      - {name: body, touch: []}
      - {name: handle, touch: [hook]}
  cup:
    parent: tableware
    split: seen
    grasp_type: hammer
    shape: open_vessel
    layout: upright_body
    size_m: [0.07, 0.14]
    parts:
      - {name: body, touch: [wrap]}
      - {name: rim, touch: []}
  wine_glass:
    parent: tableware
    split: unseen
    grasp_type: pen
    shape: open_vessel
    layout: pinch_neck
    size_m: [0.14, 0.24]
    parts:
      - {name: bowl, touch: []}
      - {name: stem, touch: [tripod]}
      - {name: foot, touch: []}
  spoon:
    parent: tableware
    split: seen
    grasp_type: pen
    shape: scoop_handle
    layout: utensil_head
    size_m: [0.14, 0.22]
    parts:
      - {name: bowl, touch: []}
      - {name: handle, touch: [tripod]}
  fork:
    parent: tableware
    split: seen
    grasp_type: pen
    shape: scoop_handle
    layout: utensil_head
    size_m: [0.15, 0.22]
    parts:
      - {name: tines, touch: []}
      - {name: handle, touch: [tripod]}
  # ------------------------------------------------------------------ containers
  bottle:
    parent: container
    split: seen
    grasp_type: hammer
    shape: bottle
    layout: upright_body
    size_m: [0.15, 0.32]
    parts:
      - {name: cap, touch: []}
      - {name: neck, touch: [], required: false}
      - {name: body, touch: [wrap]}
  detergent_bottle:
    parent: container
    split: seen
    grasp_type: hammer
    shape: handled_vessel
    layout: side_handle
    size_m: [0.20, 0.32]
    parts:
      - {name: cap, touch: []}
      - {name: body, touch: []}
      - {name: handle, touch: [wrap]}
  lotion_pump:
    parent: container
    split: seen
    grasp_type: lotion_pump
    shape: bottle
    layout: top_actuator
    size_m: [0.15, 0.25]
    parts:
      - {name: pump_head, touch: [index.distal]}
      - {name: stem, touch: []}
      - {name: body, touch: [grip_no_index]}
  spray_can:
    parent: container
    split: seen
    grasp_type: lotion_pump
    shape: bottle
    layout: top_actuator
    size_m: [0.12, 0.25]
    parts:
      - {name: actuator, touch: [index.distal]}
      - {name: shoulder, touch: []}
      - {name: body, touch: [grip_no_index]}
  trigger_sprayer:
    parent: container
    split: unseen
    grasp_type: drill
    shape: bottle
    layout: trigger_below_nozzle
    size_m: [0.22, 0.32]
    parts:
      - {name: head, touch: []}
      - {name: trigger, touch: [index.distal]}
      - {name: neck, touch: [grip_no_index]}
      - {name: body, touch: []}
  # ----------------------------------------------------------------- electronics
  mouse:
    parent: electronics
    split: seen
    grasp_type: mouse
    shape: compact_box
    layout: top_buttons_low_body
    size_m: [0.10, 0.13]
    parts:
      - {name: body, touch: [thumb.distal, ring.distal, little.distal, palm]}
      - {name: left_button, touch: [index.distal]}
      - {name: right_button, touch: [middle.distal]}
      - {name: wheel, touch: [], required: false}
  gun:
    parent: electronics
    split: seen
    grasp_type: drill
    shape: pistol
    layout: trigger_below_barrel
    size_m: [0.15, 0.28]
    parts:
      - {name: barrel, touch: []}
      - {name: grip, touch: [grip_no_index]}
      - {name: trigger, touch: [index.distal]}
      - {name: trigger_guard, touch: [], required: false}
  barcode_scanner:
    parent: electronics
    split: unseen
    grasp_type: drill
    shape: pistol
    layout: trigger_below_barrel
    size_m: [0.14, 0.20]
    parts:
      - {name: head, touch: []}
      - {name: grip, touch: [grip_no_index]}
      - {name: trigger, touch: [index.distal]}
  hair_dryer:
    parent: electronics
    split: seen
    grasp_type: drill
    shape: pistol
    layout: trigger_below_nozzle
    size_m: [0.18, 0.28]
    parts:
      - {name: nozzle, touch: []}
      - {name: body, touch: []}
      - {name: handle, touch: [grip_no_index]}
      - {name: switch, touch: [index.distal]}
  flashlight:
    parent: electronics
    split: unseen
    grasp_type: electric_shaver
    shape: cylinder_grip
    layout: thumb_switch_mid_handle
    size_m: [0.12, 0.30]
    parts:
      - {name: head, touch: []}
      - {name: switch, touch: [thumb.distal]}
      - {name: body, touch: [four_fingers_palm]}
  microphone:
    parent: electronics
    split: seen
    grasp_type: electric_shaver
    shape: handle_head
    layout: thumb_switch_mid_handle
    size_m: [0.16, 0.25]
    parts:
      - {name: head, touch: []}
      - {name: switch, touch: [thumb.distal]}
      - {name: handle, touch: [four_fingers_palm]}
  electric_shaver:
    parent: personal_care
    split: seen
    grasp_type: electric_shaver
    shape: cylinder_grip
    layout: thumb_switch_mid_handle
    size_m: [0.12, 0.18]
    parts:
      - {name: head, touch: []}
      - {name: switch, touch: [thumb.distal]}
      - {name: body, touch: [four_fingers_palm]}
  electric_toothbrush:
    parent: personal_care
    split: seen
    grasp_type: electric_shaver
    shape: slender_rod
    layout: thumb_switch_mid_handle
    size_m: [0.18, 0.26]
    parts:
      - {name: brush_head, touch: []}
      - {name: neck, touch: []}
      - {name: switch, touch: [thumb.distal]}
      - {name: handle, touch: [four_fingers_palm]}
  remote_control:
    parent: electronics
    split: seen
    grasp_type: electric_shaver
    shape: flat_slab
    layout: thumb_switch_mid_handle
    size_m: [0.14, 0.22]
    parts:
      - {name: buttons, touch: [thumb.distal]}
      - {name: body, touch: [four_fingers_palm]}
      - {name: ir_window, touch: []}
  camera:
    parent: electronics
    split: unseen
    grasp_type: lotion_pump
    shape: compact_box
    layout: top_actuator
    size_m: [0.10, 0.15]
    parts:
      - {name: lens, touch: []}
      - {name: body, touch: []}
      - {name: grip, touch: [grip_no_index]}
      - {name: shutter_button, touch: [index.distal]}
  # --------------------------------------------------------------- personal care
  scratcher:
    parent: personal_care
    split: unseen
    grasp_type: hammer
    shape: slender_rod
    layout: working_face_head
    size_m: [0.35, 0.50]
    parts:
      - {name: claw, touch: []}
      - {name: shaft, touch: []}
      - {name: handle, touch: [wrap]}
  hairbrush:
    parent: personal_care
    split: seen
    grasp_type: hammer
    shape: handle_head
    layout: working_face_head
    size_m: [0.18, 0.26]
    parts:
      - {name: head, touch: []}
      - {name: bristles, touch: []}
      - {name: handle, touch: [wrap]}
  perfume:
    parent: personal_care
    split: unseen
    grasp_type: lotion_pump
    shape: bottle
    layout: top_actuator
    size_m: [0.08, 0.15]
    parts:
      - {name: atomizer, touch: [index.distal]}
      - {name: collar, touch: [], required: false}
      - {name: body, touch: [grip_no_index]}
  tweezers:
    parent: personal_care
    split: unseen
    grasp_type: pen
    shape: pivot_levers
    layout: two_levers
    size_m: [0.08, 0.14]
    parts:
      - {name: tips, touch: []}
      - {name: arms, touch: [tripod]}
      - {name: joint, touch: []}
  # ------------------------------------------------------------------ stationery
  pen:
    parent: stationery
    split: seen
    grasp_type: pen
    shape: slender_rod
    layout: pinch_neck
    size_m: [0.12, 0.16]
    parts:
      - {name: tip, touch: []}
      - {name: grip, touch: [tripod]}
      - {name: barrel, touch: []}
      - {name: clip, touch: [], required: false}
  paintbrush:
    parent: stationery
    split: seen
    grasp_type: pen
    shape: slender_rod
    layout: pinch_neck
    size_m: [0.16, 0.28]
    parts:
      - {name: bristles, touch: []}
      - {name: ferrule, touch: [tripod]}
      - {name: handle, touch: []}
  stapler:
    parent: stationery
    split: seen
    grasp_type: mouse
    shape: compact_box
    layout: top_buttons_low_body
    size_m: [0.12, 0.20]
    parts:
      - {name: top_arm, touch: [index.distal, middle.distal, palm]}
      - {name: head, touch: []}
      - {name: base, touch: [thumb.distal, ring.distal, little.distal]}
  usb_drive:
    parent: stationery
    split: seen
    grasp_type: key
    shape: flat_slab
    layout: pinched_head
    size_m: [0.04, 0.07]
    parts:
      - {name: body, touch: [thumb.distal, index.middle]}
      - {name: connector, touch: []}
      - {name: cap, touch: [], required: false}

# Masses as the objects have them (kg): an object's mass is read off its category's range by its
# longest extent within size_m (log-linear: the smallest size gets the low end). model: solid (uniform
# over the volume) or shell (hollow and thin-walled: the mass on the surface, not a filled block);
# parts: mass fractions of heavy parts (the rest spread over the others). source: where the range
# comes from (a YCB object's published mass, or a team estimate of typical products).
masses:
  hammer: {kg: [0.3, 0.9], model: solid, parts: {head: 0.7}, source: "YCB object set (Calli et al., IEEE RAM 2015): 048_hammer 665 g; claw hammers 16-24 oz heads"}
  axe: {kg: [0.6, 1.6], model: solid, parts: {head: 0.75}, source: "estimate: typical retail weights of the category (hatchets 0.6-0.9 kg, camp axes 1.2-1.6 kg)"}
  mallet: {kg: [0.25, 0.9], model: solid, parts: {head: 0.6}, source: "estimate: typical retail weights of the category (rubber mallets 8-32 oz)"}
  wrench: {kg: [0.08, 0.45], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 042_adjustable_wrench 252 g"}
  screwdriver: {kg: [0.04, 0.15], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 043_phillips_screwdriver 97 g, 044_flat_screwdriver 98 g"}
  saw: {kg: [0.2, 0.6], model: solid, source: "estimate: typical retail weights of the category (hand saws, pruning saws)"}
  regular_pliers: {kg: [0.12, 0.35], model: solid, source: "estimate: typical retail weights of the category (6-8 inch combination pliers)"}
  self_opening_pliers: {kg: [0.08, 0.2], model: solid, source: "estimate: typical retail weights of the category (spring-loaded cutters)"}
  scissors: {kg: [0.04, 0.12], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 037_scissors 82 g"}
  drill: {kg: [0.8, 1.8], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 035_power_drill 895 g; cordless drills with battery 1.2-1.8 kg"}
  glue_gun: {kg: [0.1, 0.3], model: solid, source: "estimate: typical retail weights of the category"}
  paint_roller: {kg: [0.1, 0.3], model: solid, source: "estimate: typical retail weights of the category"}
  utility_knife: {kg: [0.05, 0.2], model: solid, source: "estimate: typical retail weights of the category"}
  tape_measure: {kg: [0.1, 0.35], model: solid, source: "estimate: typical retail weights of the category (3-8 m tapes)"}
  key: {kg: [0.005, 0.02], model: solid, source: "estimate: typical retail weights of the category (brass house and car keys)"}
  pan: {kg: [0.5, 1.5], model: shell, source: "estimate: typical retail weights of the category (aluminium to cast-iron skillets; thin walls: a shell)"}
  ladle: {kg: [0.06, 0.2], model: shell, source: "estimate: typical retail weights of the category"}
  knife: {kg: [0.03, 0.25], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 032_knife 31 g; chef's knives to 250 g"}
  spatula: {kg: [0.04, 0.15], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 033_spatula 52 g"}
  peeler: {kg: [0.02, 0.08], model: solid, source: "estimate: typical retail weights of the category"}
  teapot: {kg: [0.4, 1.2], model: shell, source: "estimate: typical retail weights of the category (empty ceramic teapots)"}
  electric_teapot: {kg: [0.8, 1.5], model: shell, source: "estimate: typical retail weights of the category (empty kettles)"}
  pitcher: {kg: [0.18, 0.8], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 019_pitcher_base 178 g (plastic); glass jugs to 0.8 kg"}
  mug: {kg: [0.1, 0.4], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 025_mug 118 g; ceramic mugs 0.3-0.4 kg"}
  cup: {kg: [0.01, 0.25], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 065 cups 13-30 g (plastic); ceramic cups to 0.25 kg"}
  wine_glass: {kg: [0.12, 0.25], model: shell, source: "estimate: typical retail weights of the category"}
  spoon: {kg: [0.02, 0.07], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 031_spoon 30 g"}
  fork: {kg: [0.02, 0.07], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 030_fork 34 g"}
  bottle: {kg: [0.1, 0.6], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 006_mustard_bottle 603 g (full); empty 0.5 l bottles 20-40 g"}
  detergent_bottle: {kg: [0.3, 1.5], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 021_bleach_cleanser 1131 g (full)"}
  lotion_pump: {kg: [0.15, 0.6], model: shell, source: "estimate: typical retail weights of the category (250-500 ml dispensers)"}
  spray_can: {kg: [0.15, 0.5], model: shell, source: "estimate: typical retail weights of the category"}
  trigger_sprayer: {kg: [0.2, 1.1], model: shell, source: "YCB object set (Calli et al., IEEE RAM 2015): 022_windex_bottle 1022 g (full)"}
  mouse: {kg: [0.06, 0.13], model: solid, source: "estimate: typical retail weights of the category (wired and wireless mice 60-130 g)"}
  gun: {kg: [0.4, 1.1], model: solid, source: "estimate: typical retail weights of the category (pistols, unloaded 0.6-1.1 kg; toy and glue guns lighter)"}
  barcode_scanner: {kg: [0.12, 0.3], model: solid, source: "estimate: typical retail weights of the category"}
  hair_dryer: {kg: [0.3, 0.8], model: solid, source: "estimate: typical retail weights of the category"}
  flashlight: {kg: [0.05, 0.45], model: solid, source: "estimate: typical retail weights of the category"}
  microphone: {kg: [0.15, 0.4], model: solid, source: "estimate: typical retail weights of the category (handheld dynamic microphones about 0.3 kg)"}
  electric_shaver: {kg: [0.1, 0.25], model: solid, source: "estimate: typical retail weights of the category"}
  electric_toothbrush: {kg: [0.08, 0.15], model: solid, source: "estimate: typical retail weights of the category"}
  remote_control: {kg: [0.05, 0.2], model: solid, source: "estimate: typical retail weights of the category (with batteries)"}
  camera: {kg: [0.2, 0.9], model: solid, source: "estimate: typical retail weights of the category (compact to DSLR bodies)"}
  scratcher: {kg: [0.03, 0.12], model: solid, source: "estimate: typical retail weights of the category"}
  hairbrush: {kg: [0.04, 0.15], model: solid, source: "estimate: typical retail weights of the category"}
  perfume: {kg: [0.1, 0.35], model: shell, source: "estimate: typical retail weights of the category (glass bottles)"}
  tweezers: {kg: [0.005, 0.03], model: solid, source: "estimate: typical retail weights of the category"}
  pen: {kg: [0.005, 0.03], model: solid, source: "YCB object set (Calli et al., IEEE RAM 2015): 040_large_marker 16 g; ballpoint pens 5-10 g"}
  paintbrush: {kg: [0.01, 0.08], model: solid, source: "estimate: typical retail weights of the category"}
  stapler: {kg: [0.1, 0.4], model: solid, source: "estimate: typical retail weights of the category"}
  usb_drive: {kg: [0.005, 0.03], model: solid, source: "estimate: typical retail weights of the category"}

# The YCB scans in ../shared/meshes/ycb/ and where they fall. category: null marks an entirely new
# category (not among the 51): the system must place it by its similarities alone.
# mass_kg: the scanned object's own published mass (YCB object set, Calli et al., IEEE RAM 2015).
ycb:
  006_mustard_bottle.ply: {category: bottle, mass_kg: 0.603, note: "squeeze bottle with a flip cap"}
  019_pitcher_base.ply: {category: pitcher, mass_kg: 0.178, note: "handled jug, lid removed"}
  021_bleach_cleanser.ply: {category: bottle, mass_kg: 1.131, note: "squeeze bottle without a moulded handle"}
  022_windex_bottle.ply: {category: trigger_sprayer, mass_kg: 1.022}
  024_bowl.ply: {category: null, mass_kg: 0.147, note: "new: bowl; nearest shape group open_vessel"}
  025_mug.ply: {category: mug, mass_kg: 0.118}
  028_skillet_lid.ply: {category: null, mass_kg: 0.652, note: "new: pot lid with a knob; nearest layout top_buttons_low_body"}
  030_fork.ply: {category: fork, mass_kg: 0.034}
  031_spoon.ply: {category: spoon, mass_kg: 0.03}
  032_knife.ply: {category: knife, mass_kg: 0.031}
  033_spatula.ply: {category: spatula, mass_kg: 0.0515}
  035_power_drill.ply: {category: drill, mass_kg: 0.895}
  037_scissors.ply: {category: scissors, mass_kg: 0.082}
  040_large_marker.ply: {category: pen, mass_kg: 0.0158, note: "marker"}
  042_adjustable_wrench.ply: {category: wrench, mass_kg: 0.252}
  043_phillips_screwdriver.ply: {category: screwdriver, mass_kg: 0.097}
  044_flat_screwdriver.ply: {category: screwdriver, mass_kg: 0.0984}
  048_hammer.ply: {category: hammer, mass_kg: 0.665}
  050_medium_clamp.ply: {category: null, mass_kg: 0.059, note: "new: spring clamp; nearest self_opening_pliers"}
  065-a_cups.ply: {category: cup, mass_kg: 0.013}
