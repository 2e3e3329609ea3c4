# simulator_node parameters (ros2 run tactile_sim simulator_node --ros-args --params-file <this>).
# Installed to share/tactile_sim/config/. Keyed '/**' so the file applies under any namespace and
# node name (-r __ns:=/left, -r __node:=left_sim); -p on the command line beats it. Values are the
# defaults. tests/ros/test_ros_params.py checks that every parameter is here and valid.
/**:
  ros__parameters:
    objects: [banana, cup, drill, large_clamp, mustard_side, mustard_up, cracker_box, cereal_box,
              jello_box, granola_box, racquetball, volleyball, basketball, gravy_can, tuna_can,
              salmon_can]
    resolution: 64          # taxels per side over 256 mm
    press_depth: 0.010      # m
    noise_sigma: 0.001      # N per taxel reading
    seed: 0                 # noise, pose subset and publishing order
    mesh_dir: ''            # '' = built-in stand-ins for the YCB objects
    catalogue: ''           # object catalogue YAML; '' = the paper's 16 classes
    rate_hz: 100.0          # frames per second (runtime-settable)
    mode: poses             # poses | press_sequence | press_in_time
    poses_per_object: 0     # 0 = all 360 perturbations of the paper's grid
    perturbations: [-1]     # explicit pose indices 0..359 (e.g. a test split); [-1] = unset
    press_steps: 100        # press_sequence mode: frames per press
    press_duration_s: 0.1   # press_in_time: s from the object's top to press_depth
    press_hold_s: 0.02      # press_in_time: s held at press_depth
    press_release_s: 0.02   # press_in_time: s back to the object's top
    press_approach_s: 0.01  # press_in_time: s of noise-only frames before the object's top
    press_shape: linear     # press_in_time: linear | smooth (minimum jerk)
    max_frames: 0           # 0 = cycle forever
    wait_for_subscribers: 0 # hold the first frame until tactile/image has this many subscribers
    wait_for_press_subscribers: 0  # press_in_time: also until tactile/true_press has this many
    frame_id: ''            # '' = from the namespace: tactile_skin at /, left/tactile_skin under /left
