# The ltlkit kitchen: a top-down view of the NatSGLD soup kitchen, normalized to [0, 1]^2.
# x runs left to right, y away from the robot; the robot's hand rests near (0.1, 0.1).
# Format: docs/workspace.md. Borders are inclusive. aliases and description name each region
# in words for ltlkit.translate (they are not propositions).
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
  - {name: counter, kind: box, lo: [0.02, 0.14], hi: [0.98, 0.76], color: "#efe4d2",
     aliases: ["countertop", "work surface", "kitchen counter"],
     description: "the work surface that holds everything below the shelf"}
  # --- stove: two burners inside it, knobs in front of it --------------------------------
  - {name: stove, kind: box, lo: [0.38, 0.45], hi: [0.62, 0.72], color: "#4a4e54",
     aliases: ["cooktop", "hob", "range", "gas stove"],
     description: "the gas stove with two burners"}
  - {name: burner_left, kind: disc, center: [0.44, 0.585], radius: 0.045, props: [hot],
     color: "#d9534f",
     aliases: ["left burner", "left hob"],
     description: "the left gas burner of the stove, under the frying pan"}
  - {name: burner_right, kind: disc, center: [0.56, 0.585], radius: 0.045, props: [hot],
     color: "#d9534f",
     aliases: ["right burner", "right hob"],
     description: "the right gas burner of the stove, under the pot"}
  - {name: knob_left, kind: box, lo: [0.41, 0.33], hi: [0.47, 0.39], color: "#8d939a",
     aliases: ["left knob", "left dial", "left stove knob"],
     description: "the knob that turns the left burner on and off"}
  - {name: knob_right, kind: box, lo: [0.53, 0.33], hi: [0.59, 0.39], color: "#8d939a",
     aliases: ["right knob", "right dial", "right stove knob"],
     description: "the knob that turns the right burner on and off"}
  # --- cookware beside the stove ----------------------------------------------------------
  - {name: pan, kind: disc, center: [0.26, 0.60], radius: 0.06, color: "#2f3236",
     aliases: ["frying pan", "skillet", "saucepan"],
     description: "a frying pan for cooking"}
  - {name: pot, kind: disc, center: [0.74, 0.60], radius: 0.06, color: "#6c7a89",
     aliases: ["cooking pot", "soup pot", "pot of water"],
     description: "a pot of water for the soup"}
  - {name: lid, kind: disc, center: [0.90, 0.60], radius: 0.04, color: "#aab6c2",
     aliases: ["pot lid", "cover"],
     description: "the lid that covers the pot"}
  # --- preparation and serving ------------------------------------------------------------
  - name: cutting_board
    aliases: ["chopping board", "board", "cutting board"]
    description: "a wooden board to cut vegetables on"
    kind: polygon
    vertices: [[0.065, 0.26], [0.195, 0.26], [0.22, 0.285], [0.22, 0.395], [0.195, 0.42],
               [0.065, 0.42], [0.04, 0.395], [0.04, 0.285]]
    color: "#c8a165"
  - {name: knife, kind: box, lo: [0.28, 0.26], hi: [0.34, 0.40], color: "#b7bec6",
     aliases: ["kitchen knife", "blade"],
     description: "a sharp kitchen knife for cutting"}
  - {name: spoon, kind: box, lo: [0.66, 0.26], hi: [0.72, 0.40], color: "#c9c9c9",
     aliases: ["ladle", "wooden spoon"],
     description: "a spoon for stirring the soup"}
  - {name: sink, kind: box, lo: [0.78, 0.20], hi: [0.97, 0.40], color: "#9ec9e2",
     aliases: ["basin", "wash basin"],
     description: "the sink with running water for washing"}
  - {name: bowl, kind: disc, center: [0.50, 0.21], radius: 0.05, color: "#f4f1ea",
     aliases: ["serving bowl", "soup bowl"],
     description: "a bowl to serve the soup in"}
  # --- the shelf and what stands on it ------------------------------------------------------
  - {name: shelf, kind: box, lo: [0.03, 0.80], hi: [0.97, 0.96], color: "#a47551",
     aliases: ["pantry shelf", "rack"],
     description: "the shelf holding the vegetables and seasonings"}
  - {name: onion, kind: disc, center: [0.075, 0.88], radius: 0.03, props: [vegetable],
     color: "#9d4b73",
     aliases: ["red onion"],
     description: "an onion, a vegetable"}
  - {name: tomato, kind: disc, center: [0.17, 0.88], radius: 0.03, props: [vegetable],
     color: "#e63946",
     aliases: ["red tomato"],
     description: "a tomato, a red vegetable"}
  - {name: carrot, kind: box, lo: [0.24, 0.84], hi: [0.29, 0.92], props: [vegetable],
     color: "#f4a261",
     aliases: ["orange carrot"],
     description: "a carrot, an orange root vegetable"}
  - {name: potato, kind: disc, center: [0.36, 0.88], radius: 0.03, props: [vegetable],
     color: "#c9a66b",
     aliases: ["spud"],
     description: "a potato, a starchy vegetable"}
  - {name: celery, kind: box, lo: [0.43, 0.84], hi: [0.48, 0.92], props: [vegetable],
     color: "#90be6d",
     aliases: ["celery stalk"],
     description: "a celery stalk, a green vegetable"}
  - {name: apple, kind: disc, center: [0.55, 0.88], radius: 0.03, color: "#c1121f",
     aliases: ["green apple"],
     description: "an apple, a fruit"}
  - {name: basil, kind: disc, center: [0.645, 0.88], radius: 0.03, props: [seasoning],
     color: "#2a9d8f",
     aliases: ["basil leaves", "herbs"],
     description: "basil, a green herb for seasoning"}
  - {name: salt, kind: disc, center: [0.74, 0.88], radius: 0.03, props: [seasoning],
     color: "#fdfdfd",
     aliases: ["salt shaker"],
     description: "salt for seasoning"}
  - {name: pepper, kind: disc, center: [0.835, 0.88], radius: 0.03, props: [seasoning],
     color: "#3d3d3d",
     aliases: ["pepper grinder", "black pepper"],
     description: "ground black pepper for seasoning"}
  - {name: oil, kind: box, lo: [0.905, 0.835], hi: [0.955, 0.925], color: "#e9c46a",
     aliases: ["olive oil", "cooking oil", "oil bottle"],
     description: "a bottle of cooking oil"}
