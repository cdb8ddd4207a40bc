# Parameters of the avatarpose refiner node (avatarpose_ros.config.RefinerConfig; the same keys work for
# `refiner --config FILE` with --bag or --dds). Use with:
#   ros2 run avatarpose_ros refiner --ros-args --params-file config/refiner.yaml
#   ros2 launch avatarpose_ros refiner.launch.py params_file:=config/refiner.yaml
avatarpose_refiner:
  ros__parameters:
    # Camera namespaces: each has <ns>/image_raw, <ns>/mask, <ns>/camera_info, <ns>/keypoints.
    # Empty: every camera found in a bag (the live transports need the list).
    cameras: [cam0, cam1, cam2, cam3]
    # Frame of the outputs and of the camera poses on /tf_static (world -> camN_optical_frame).
    world_frame: world
    # Per-camera topic names, relative to the camera namespace. An image topic ending in "compressed"
    # carries sensor_msgs/CompressedImage (jpeg/png).
    image_topic: image_raw
    mask_topic: mask
    keypoints_topic: keypoints
    camera_info_topic: camera_info
    # Subscribe to images / masks (keypoints alone suffice for the init stage; images feed the overlay).
    use_images: true
    use_masks: true
    # Where the 2D keypoints come from: avatarpose (avatarpose_msgs/PersonKeypoints2DArray on
    # <ns>/keypoints_topic) or hri (a ROS4HRI / REP-155 body detector per camera: hri_msgs/IdsList on
    # <ns>/humans/bodies/tracked and hri_msgs/Skeleton2D on <ns>/humans/bodies/<body_id>/skeleton2d;
    # keypoints_topic then defaults to humans/bodies/tracked). docs/ros.md has the wiring.
    keypoints_source: avatarpose
    # An upstream tracker's avatarpose_msgs/SMPLPersonArray topic, used instead of keypoints ("" = off).
    people_in_topic: ""
    # An OpenCV calibration folder (intri.yml, extri.yml) instead of camera_info + /tf_static ("" = off).
    calibration: ""
    # Synchronised frames per processing window, and how many frames it slides by (1 <= stride <= window).
    # Outputs of a window go out when its last frame arrives: latency ~ window / fps + processing.
    window: 16
    stride: 16
    # Bags only: the whole bag as one window (best tracks, no live outputs).
    offline: false
    # Synchronisation (message_filters ApproximateTimeSynchronizer): messages of one frame lie within
    # `slop` seconds; `queue_size` messages are kept per input (also the DDS/rclpy reader depth).
    slop: 0.01
    queue_size: 30
    # Windows waiting for the worker; when full, the oldest is dropped (warned, counted in /diagnostics).
    work_queue: 4
    # Live: a camera silent for this many seconds (of message stamps) is dropped, the others go on, and it
    # is taken back in when it sends again (bags need no timeout: frames form over the cameras present).
    camera_timeout: 0.5
    # Detections kept per camera image (the highest scoring); more are counted and warned about once.
    max_people: 20
    # A stamp this many seconds ahead of the newest accepted one is refused (counted) unless every camera
    # goes there: one wild stamp cannot make the others look silent. Keep it above the transport's reordering.
    max_stamp_jump: 10.0
    # init: initialisation (association, triangulation, tracking, SMPL fit).
    # full: init, then avatar-guided refinement (personal avatars rendered against images and masks).
    stage: init
    # Preset of the init stage: default, or joints (no SMPL fit: tracked 3D joints only, low latency).
    preset: default
    # Preset of the refinement (stage full): cpu_fast (2 CPU cores, ~3 min per 16-frame window of two
    # people) or gpu_quality (the release's schedule sizes, for one GPU with device: cuda).
    refine_preset: cpu_fast
    # A person not seen for this many seconds (of stamps) loses their avatar (it is relearned if they return).
    avatar_timeout: 5.0
    # Seed of the refinement: the same input and seed give the same output (exactly so on one torch thread).
    seed: 0
    # Progress bars of avatar learning and pose refinement (bag runs).
    progress: false
    # SMPL model file (.npz or chumpy .pkl); "" = the bundled open model.
    body_model: ""
    # torch device of the stages: cpu or cuda.
    device: cpu
    # A REP-155 TF frame body_<track id> per person on /tf.
    publish_tf: true
    # Camera whose image gets the skeletons drawn on <output_prefix>/overlay ("" = none, auto = first).
    overlay_camera: auto
    # Namespace of the outputs: <prefix>/people (SMPLPersonArray), <prefix>/markers (MarkerArray),
    # <prefix>/overlay (Image); /tf and /diagnostics are global.
    output_prefix: /avatarpose
    # QoS of image, mask and camera_info subscriptions: sensor_data (best effort, matches every camera
    # driver) or reliable (lossless; the publishers must be reliable too, e.g. `refiner play --reliable`).
    sensor_qos: sensor_data
    # Live transports: frame periods over which a window's outputs are spread, frame by frame, so that
    # ROS's default depth-10 subscribers lose none (0 = all at once; 1 = the last frame at most one frame
    # period later than at once; = stride: at the input frame rate). Bag runs are not paced.
    output_spread: 1.0
    # --dds: the ROS 2 distro whose message layouts and type hashes go on the wire (humble, iron, jazzy,
    # kilted); rmw_dds_common's Gid on ros_discovery_info is 24 bytes up to humble, 16 from iron.
    ros_distro: humble
