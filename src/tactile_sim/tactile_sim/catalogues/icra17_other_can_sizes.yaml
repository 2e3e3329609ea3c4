# Ablation of icra17.yaml (docs/classification.md, the open question): the same 16 classes with
# the other three short can sizes of press_cans.m (the paper names no size; the default uses
# 307x113, 211x109, 404x307). Everything but the three cans is identical to icra17.yaml.
# YCB meshes: `mesh` is looked up in --mesh-dir (.ply/.obj/.stl, metres), one sphere per vertex of
# radius 2 x mean nearest-neighbour distance, centred on the vertex centroid and turned by `rotation`
# (the final ICRA17.m orientations, R = product of the listed factors); without --mesh-dir the
# built-in `standin` approximation is used. Sources of every number: docs/simulator.md.
format: tactile_sim.catalogue
version: 1
classes:
  - {name: banana, mesh: banana, sphere_radius: auto, standin: banana}
  - {name: cup, mesh: cup, sphere_radius: auto, standin: cup}
  - {name: drill, mesh: drill, sphere_radius: auto, rotation: [[y, 270], [z, 56.25]], standin: drill}
  - {name: large_clamp, display: large clamp, mesh: largeclamp, sphere_radius: auto,
     rotation: [[y, 270]], standin: large_clamp}
  - {name: mustard_side, display: mustard bottle - side, mesh: mustard, sphere_radius: auto,
     rotation: [[y, 270], [z, 30]], standin: mustard_side}
  - {name: mustard_up, display: mustard bottle - up, mesh: mustard, sphere_radius: auto,
     rotation: [[z, 30]], standin: mustard_up}
  # boxes: initBoxObject shells of 1.5 mm spheres, pressed face L x W, thin 6 mm slab (ICRA17.m)
  - {name: cracker_box, display: cracker box, box: {size: [0.158, 0.060, 0.006], sphere_radius: 0.0015}}
  - {name: cereal_box, display: cereal box, box: {size: [0.197, 0.051, 0.006], sphere_radius: 0.0015}}
  - {name: jello_box, display: jello box, box: {size: [0.085, 0.050, 0.006], sphere_radius: 0.0015}}
  - {name: granola_box, display: granola bars box, box: {size: [0.141, 0.100, 0.006], sphere_radius: 0.0015}}
  # balls: one sphere each (press_sports.m)
  - {name: racquetball, ball: {radius: 0.0285}}
  - {name: volleyball, ball: {radius: 0.1035}}
  - {name: basketball, ball: {radius: 0.1194}}
  # cans: upright initCylinderObject shells of 5 mm spheres, press_cans.m sizes 300x109 (gravy),
  # 301x106 (tuna) and 603x405 (salmon): diameter x height 76.2x39.7, 77.8x34.9, 157.2x109.5 mm
  - {name: gravy_can, display: gravy can, can: {diameter: 0.0762, height: 0.0397, sphere_radius: 0.005}}
  - {name: tuna_can, display: tuna can, can: {diameter: 0.0778, height: 0.0349, sphere_radius: 0.005}}
  - {name: salmon_can, display: salmon can, can: {diameter: 0.1572, height: 0.1095, sphere_radius: 0.005}}
