# Parameters of the controller node (docs/nodes.md, docs/control.md). Run with
#   ros2 run reentry_id_ros controller --ros-args --params-file config/controller.yaml
# and the simulator with control:=external.
controller:
  ros__parameters:
    use_sim_time: true            # ROS time follows /clock; decisions follow the samples' stamps
    # triples: time from the first sample (s), alpha offset from trim (deg), bank angle (deg)
    schedule: [2.0, 1.0, 0.0, 6.0, 1.0, 10.0, 10.0, -1.0, 10.0, 14.0, -1.0, -10.0,
               18.0, 1.0, -10.0, 22.0, 0.0, 10.0, 26.0, 0.0, 0.0]
    adapt: true                   # re-design the gains from the fused estimates
    dt: 0.03                      # s, the simulator's sample period
    update_delay: 1.5             # s after a window's end its estimate is considered
    max_change: 0.5               # relative change of the gains per accepted estimate
    max_deviation: 0.5            # relative distance of the gains from the a-priori design
    wait_for_subscribers: 1       # take the states once the simulator hears the commands
