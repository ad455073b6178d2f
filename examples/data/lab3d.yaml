# A small 3-D workspace (metres): a table top with a cup (ball) and a no-go box above it.
# Format: docs/workspace.md.
name: lab3d
bounds: [[0, 0, 0], [2, 1, 1.5]]
regions:
  - {name: table, kind: box, lo: [0.2, 0.1, 0.0], hi: [1.8, 0.9, 0.75]}
  - {name: cup, kind: ball, center: [1.4, 0.5, 0.85], radius: 0.1, props: [graspable]}
  - {name: lamp, kind: box, lo: [0.8, 0.3, 1.1], hi: [1.1, 0.7, 1.5], props: [hot]}
  - {name: home, kind: ball, center: [0.3, 0.5, 1.0], radius: 0.1}
