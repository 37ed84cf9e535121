rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 10000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 1530
  topics_with_message_count:
  - topic_metadata:
      name: /platoon/config
      type: platoon_msgs/msg/PlatoonConfig
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline: &id001
          sec: 9223372036
          nsec: 854775807
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_1e47e1e6834d23f540bf09de7b81301f8f0a1ece858b8b2ab3077f94e47c6c1d
    message_count: 1
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 201
  - topic_metadata:
      name: /platoon/leader/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_1/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_1/disturbance
      type: platoon_msgs/msg/Disturbance
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 89
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6b4a39e21e0b7041b669f1ec1199c0c65fe7258e6e21d97148c518dbe736122c
    message_count: 5
  - topic_metadata:
      name: /platoon/vehicle_2/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_2/disturbance
      type: platoon_msgs/msg/Disturbance
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 89
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6b4a39e21e0b7041b669f1ec1199c0c65fe7258e6e21d97148c518dbe736122c
    message_count: 4
  - topic_metadata:
      name: /platoon/vehicle_3/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_3/disturbance
      type: platoon_msgs/msg/Disturbance
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 89
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6b4a39e21e0b7041b669f1ec1199c0c65fe7258e6e21d97148c518dbe736122c
    message_count: 4
  - topic_metadata:
      name: /platoon/vehicle_4/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_4/disturbance
      type: platoon_msgs/msg/Disturbance
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 89
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6b4a39e21e0b7041b669f1ec1199c0c65fe7258e6e21d97148c518dbe736122c
    message_count: 4
  - topic_metadata:
      name: /platoon/vehicle_5/state
      type: platoon_msgs/msg/VehicleState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 31
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_162d411f9c07870ef796cdb150e4a6d3eb85327feb3e52567f7a289ed28e75ab
    message_count: 201
  - topic_metadata:
      name: /platoon/vehicle_5/disturbance
      type: platoon_msgs/msg/Disturbance
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 89
        reliability: reliable
        durability: transient_local
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6b4a39e21e0b7041b669f1ec1199c0c65fe7258e6e21d97148c518dbe736122c
    message_count: 4
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
    message_count: 0
  - topic_metadata:
      name: /platoon/poses
      type: geometry_msgs/msg/PoseArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id001
        liveliness: automatic
        liveliness_lease_duration: *id001
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0
    message_count: 101
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - step-pulse_0.mcap
  files:
  - path: step-pulse_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 10000000000
    message_count: 1530
  custom_data:
    status: completed
    run_id: 0f2b1e25c0c1
    mode: reference
    num_vehicles: '5'
    num_steps: '200'
    message: reference run completed
    integrator: sampled
    engine: reference
  ros_distro: kilted
