# classifier_node parameters (ros2 run tactile_classify classifier_node --ros-args --params-file <this>
# -p model_path:=/path/to/model.npz). Keyed '/**' so the file applies under any namespace and node
# name. model_path is required (the node refuses '' and says so); -p on the command line beats this file.
/**:
  ros__parameters:
    model_path: ''        # the .npz/.json pair written by `train` (required)
    catalogue: ''         # refuse a model whose classes are not this catalogue's; '' = no check
    spec_timeout_s: 0.0   # 0 = wait for the latched tactile/measurement_spec forever; > 0: exit 3 after that
    decision_rule: consecutive  # calibrated models: one tactile/decision per press; consecutive | sequential | none
    decision_threshold: 0.9     # probability a decision needs
    decision_frames: 3          # consecutive: frames in a row; sequential: frames since onset before deciding
    evidence_weight: 1.0        # sequential: weight of each frame's log-probabilities
    travel_buffer: 2000         # depth-binned models: travels kept for frames on their way
    travel_tolerance_s: 0.0     # depth-binned models: 0 = a frame takes its own stamp's travel
    min_force: -0.02      # raw/block_average models: frames with a taxel below (N) are dropped
    max_force: 0.2        # raw/block_average models: frames with a taxel above (N) are dropped
    stale_timeout_s: 1.0  # s: /diagnostics WARN when the input is silent longer (docs/reliability.md)
    min_rate_hz: 0.0      # Hz: /diagnostics WARN when the input is slower; 0 = no check
    reliable_input: false # true: reliable keep-all input (lossless `tactile replay --rate 0`)
