# The single-skin demo graph: simulator -> compressor (SBHE m = 64) -> classifier.
#   tactile run demo -p model_path:=MODEL.json [--processes]
# (MODEL.json: `train`, or the one `demo` caches under ~/.cache/tactile_skin/). `demo` starts
# this graph through the runner with its own model and held-out touches.
nodes:
  - package: tactile_cs
    executable: compressor_node
    parameters: {m: 64, seed: 0}
  - package: tactile_classify
    executable: classifier_node
    parameters: {model_path: ''}     # required: give it with -p model_path:=...
  - package: tactile_sim
    executable: simulator_node
    parameters: {rate_hz: 100.0}
