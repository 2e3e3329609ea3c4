# recovery_node parameters (ros2 run tactile_cs recovery_node --ros-args --params-file <this>).
recovery_node:
  ros__parameters:
    noise_sigma: 0.001     # N, sets the wavelet soft-threshold weight
    max_iter: 300          # FISTA iterations per frame (cap)
    warm_start: true       # start from the previous recovered frame
    frame_id: tactile_skin
    queue_depth: 5         # recovery is slower than the stream: keep only the newest measurements
