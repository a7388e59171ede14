# ROS 2 parameters of every node (the params-file format of `ros2 run ... --ros-args --params-file`).
# Each node's parameters are declared from its own parameter struct; a key here that the node does not know is
# an error at start-up. Every parameter can be read and set while running over the parameter services.
/**:
  ros__parameters:
    use_sim_time: false
joint_state_sim:
  ros__parameters:
    rate_hz: 200.0
