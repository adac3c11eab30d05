# Parameters of the simulator node cea_arm_sim (see doc/sim.md).
#   ros2 run cea_arm_sim sim --ros-args --params-file $(ros2 pkg prefix cea_arm_sim)/share/cea_arm_sim/config/sim.yaml
/**:
  ros__parameters:
    mode: lockstep                # lockstep | realtime
    physics_step: 0.0001          # RK4 step [s]
    publish_rate: 1000.0          # joint_states and /clock [Hz]; 1/rate = whole multiple of physics_step
    initial_positions: [-1.0, 0.0, -1.0, -1.0, -1.0, -1.0]   # q_di of the report [rad]
    initial_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # [rad/s]
    # torque_limits: [N m] per joint; default tau_max * r_red from the model parameters
    lockstep_timeout: 1.0         # lockstep: wall s to wait for the answering command
    command_timeout: 0.1          # realtime: wall s without commands before the brakes engage
