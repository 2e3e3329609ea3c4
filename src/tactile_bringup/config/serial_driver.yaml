# serial_driver_node parameters (ros2 run tactile_driver serial_driver_node --ros-args --params-file <this>).
# Keyed '/**' so the file applies under any namespace and node name. Values are the defaults.
/**:
  ros__parameters:
    port: /dev/ttyACM0          # better: the /dev/serial/by-id/usb-... link, which survives re-plugging
    baudrate: 1000000           # ignored by USB CDC devices
    frame_id: ''                # '' = tactile_skin prefixed by the namespace
    expected_side: 0            # accept only N x N frames of this N (0 = any)
    reconnect_min_s: 0.1        # back-off after the device is lost, doubling up to reconnect_max_s
    reconnect_max_s: 2.0
    clock_window_s: 10.0        # device -> ROS clock offset: minimum over this much device time
    latency_s: 0.0              # known constant acquisition-to-arrival latency
    calibration_path: ''        # per-taxel offset/gain JSON; ~/tare writes it
    tare_frames: 100
    tare_timeout_s: 10.0
    label: ''                   # class id being touched: also publish tactile/true_label (recording)
    label_min_force: 0.0
    wait_for_subscribers: 0
