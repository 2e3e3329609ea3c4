# Two skins side by side, one full chain per namespace (/left, /right), no crosstalk:
#   tactile run two_skins -p model_path:=MODEL.json [--processes]
# Topics: /left/tactile/image, /left/tactile/label, ... and /right/...; skin frames
# left/tactile_skin and right/tactile_skin (derived from the namespace); /diagnostics names each
# node by its fully qualified name (/left/classifier_node: messages).
nodes:
  - {package: tactile_cs, executable: compressor_node, namespace: /left, parameters: {m: 64, seed: 0}}
  - {package: tactile_classify, executable: classifier_node, namespace: /left,
     parameters: {model_path: ''}}
  - {package: tactile_sim, executable: simulator_node, namespace: /left,
     parameters: {rate_hz: 100.0, seed: 1, objects: [banana, cup, drill, large_clamp, mustard_side,
                                                     mustard_up, cracker_box, cereal_box]}}
  - {package: tactile_cs, executable: compressor_node, namespace: /right, parameters: {m: 64, seed: 0}}
  - {package: tactile_classify, executable: classifier_node, namespace: /right,
     parameters: {model_path: ''}}
  - {package: tactile_sim, executable: simulator_node, namespace: /right,
     parameters: {rate_hz: 100.0, seed: 2, objects: [jello_box, granola_box, racquetball,
                                                      volleyball, basketball, gravy_can, tuna_can,
                                                      salmon_can]}}
