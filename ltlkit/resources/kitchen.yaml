# The ltlkit kitchen: a top-down view of the NatSGLD soup kitchen, normalized to [0, 1]^2.
# x runs left to right, y away from the robot; the robot's hand rests near (0.1, 0.1).
# Format: docs/workspace.md. Borders are inclusive.
#
#   shelf (y 0.80-0.96): onion tomato carrot potato celery apple basil salt pepper oil
#   y 0.45-0.72:         pan | stove (burner_left, burner_right) | pot | lid
#   y 0.26-0.42:         cutting_board | knife | knob_left knob_right | spoon | sink
#   y 0.16-0.26:         bowl
# Free corridors between neighbouring objects are at least 0.06 wide (the shelf items stand
# 0.035-0.04 apart; reach each from the free aisle below them, y 0.72-0.84); pot, pan, lid, knobs,
# board, knife, spoon, sink, bowl and every shelf item are reachable from (0.1, 0.1) without
# entering the stove.
name: kitchen
description: NatSGLD-style soup kitchen (normalized top-down layout)
bounds: [[0.0, 0.0], [1.0, 1.0]]
regions:
  # --- work surface -------------------------------------------------------------------
  - {name: counter, kind: box, lo: [0.02, 0.14], hi: [0.98, 0.76], color: "#efe4d2"}
  # --- stove: two burners inside it, knobs in front of it --------------------------------
  - {name: stove, kind: box, lo: [0.38, 0.45], hi: [0.62, 0.72], color: "#4a4e54"}
  - {name: burner_left, kind: disc, center: [0.44, 0.585], radius: 0.045, props: [hot],
     color: "#d9534f"}
  - {name: burner_right, kind: disc, center: [0.56, 0.585], radius: 0.045, props: [hot],
     color: "#d9534f"}
  - {name: knob_left, kind: box, lo: [0.41, 0.33], hi: [0.47, 0.39], color: "#8d939a"}
  - {name: knob_right, kind: box, lo: [0.53, 0.33], hi: [0.59, 0.39], color: "#8d939a"}
  # --- cookware beside the stove ----------------------------------------------------------
  - {name: pan, kind: disc, center: [0.26, 0.60], radius: 0.06, color: "#2f3236"}
  - {name: pot, kind: disc, center: [0.74, 0.60], radius: 0.06, color: "#6c7a89"}
  - {name: lid, kind: disc, center: [0.90, 0.60], radius: 0.04, color: "#aab6c2"}
  # --- preparation and serving ------------------------------------------------------------
  - name: cutting_board
    kind: polygon
    vertices: [[0.065, 0.26], [0.195, 0.26], [0.22, 0.285], [0.22, 0.395], [0.195, 0.42],
               [0.065, 0.42], [0.04, 0.395], [0.04, 0.285]]
    color: "#c8a165"
  - {name: knife, kind: box, lo: [0.28, 0.26], hi: [0.34, 0.40], color: "#b7bec6"}
  - {name: spoon, kind: box, lo: [0.66, 0.26], hi: [0.72, 0.40], color: "#c9c9c9"}
  - {name: sink, kind: box, lo: [0.78, 0.20], hi: [0.97, 0.40], color: "#9ec9e2"}
  - {name: bowl, kind: disc, center: [0.50, 0.21], radius: 0.05, color: "#f4f1ea"}
  # --- the shelf and what stands on it ------------------------------------------------------
  - {name: shelf, kind: box, lo: [0.03, 0.80], hi: [0.97, 0.96], color: "#a47551"}
  - {name: onion, kind: disc, center: [0.075, 0.88], radius: 0.03, props: [vegetable],
     color: "#9d4b73"}
  - {name: tomato, kind: disc, center: [0.17, 0.88], radius: 0.03, props: [vegetable],
     color: "#e63946"}
  - {name: carrot, kind: box, lo: [0.24, 0.84], hi: [0.29, 0.92], props: [vegetable],
     color: "#f4a261"}
  - {name: potato, kind: disc, center: [0.36, 0.88], radius: 0.03, props: [vegetable],
     color: "#c9a66b"}
  - {name: celery, kind: box, lo: [0.43, 0.84], hi: [0.48, 0.92], props: [vegetable],
     color: "#90be6d"}
  - {name: apple, kind: disc, center: [0.55, 0.88], radius: 0.03, color: "#c1121f"}
  - {name: basil, kind: disc, center: [0.645, 0.88], radius: 0.03, props: [seasoning],
     color: "#2a9d8f"}
  - {name: salt, kind: disc, center: [0.74, 0.88], radius: 0.03, props: [seasoning],
     color: "#fdfdfd"}
  - {name: pepper, kind: disc, center: [0.835, 0.88], radius: 0.03, props: [seasoning],
     color: "#3d3d3d"}
  - {name: oil, kind: box, lo: [0.905, 0.835], hi: [0.955, 0.925], color: "#e9c46a"}
