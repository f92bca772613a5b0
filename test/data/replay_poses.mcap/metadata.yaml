rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 3072421890
  files:
  - duration:
      nanoseconds: 3072421890
    message_count: 279
    path: replay_poses.mcap.mcap
    starting_time:
      nanoseconds_since_epoch: 1797216861462344457
  message_count: 279
  relative_file_paths:
  - replay_poses.mcap.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797216861462344457
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 93
    topic_metadata:
      name: /jetbot1/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 93
    topic_metadata:
      name: /jetbot2/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 93
    topic_metadata:
      name: /jetbot3/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  version: 9
