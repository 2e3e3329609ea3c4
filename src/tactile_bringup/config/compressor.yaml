# compressor_node parameters (ros2 run tactile_cs compressor_node --ros-args --params-file <this>).
# Keyed '/**' so the file applies under any namespace and node name. All runtime-settable: a
# change rebuilds Phi and re-publishes the latched spec. Values are the defaults.
/**:
  ros__parameters:
    m: 64             # measurements per frame (the paper: 1024, 256, 64, 16, 4, 1)
    block_size: 32    # SBHE block size B
    seed: 0           # seed of Phi; a classifier only accepts the Phi it was trained on
    kind: sbhe        # sbhe | sbhe_stratified | gaussian | bernoulli (dense kinds: block_size = 4096)
    resolution: 64    # expected input image side
    chain_bits: 0           # measurement chain (tactile_cs.core.chain): ADC bits; 0 = no ADC
    chain_full_scale: 0.0   # N of the analog sum: ADC range +-this (saturates beyond); 0 = infinite
    chain_sigma_x: 0.0      # N per taxel: taxel noise before the sum
    chain_sigma_y: 0.0      # N of the sum: measurement noise after it
    chain_gain_sigma: 0.0   # relative per-taxel gain mismatch
    chain_seed: 0           # seed of the gains and noise
    chain_channels: 1       # channels digitising in parallel (timing only)
    chain_rate_hz: 0.0      # measurements per second per channel (timing only); 0 = not modelled
    min_force: -0.02  # N: frames with a taxel below are dropped as out_of_range
    max_force: 0.2    # N: frames with a taxel above are dropped as out_of_range
    stale_timeout_s: 1.0  # s: /diagnostics WARN when tactile/image is silent longer (docs/reliability.md)
    min_rate_hz: 0.0      # Hz: /diagnostics WARN when tactile/image is slower; 0 = no check
    reliable_input: false # true: reliable keep-all input and output (lossless `tactile replay --rate 0`)
