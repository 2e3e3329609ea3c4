# recovery_node parameters (ros2 run tactile_cs recovery_node --ros-args --params-file <this>).
# Keyed '/**' so the file applies under any namespace and node name. Values are the defaults.
/**:
  ros__parameters:
    noise_sigma: 0.001     # N, sets the wavelet soft-threshold weight
    max_iter: 300          # FISTA iterations per frame (cap)
    warm_start: true       # start from the previous recovered frame
    frame_id: ''           # '' = from the namespace: tactile_skin at /, left/tactile_skin under /left
    queue_depth: 5         # recovery is slower than the stream: keep only the newest measurements
    stale_timeout_s: 1.0   # s: /diagnostics WARN when tactile/measurements is silent longer
    min_rate_hz: 0.0       # Hz: /diagnostics WARN when tactile/measurements is slower; 0 = no check
