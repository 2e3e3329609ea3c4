# classifier_node parameters (ros2 run tactile_classify classifier_node --ros-args --params-file <this>
# -p model_path:=/path/to/model.npz). model_path is required; -p on the command line beats this file.
classifier_node:
  ros__parameters:
    model_path: ''        # the .npz/.json pair written by `train` (required)
    spec_timeout_s: 10.0  # wait this long for the compressor's latched /tactile/measurement_spec
