# Parameters shared by every node of the 'platform' scenario. Each package's own
# config/platform.yaml (if any) is loaded first; this file is loaded after it and wins.
/**:
  ros__parameters:
    use_sim_time: true
# Trials run at 3x real time: at 5x the controller's 100 Hz sim-time loop falls behind on a
# loaded 2-core machine (see docs/policy.md); the simulator alone runs faster (docs/simulator.md).
sim_bridge:
  ros__parameters:
    real_time_factor: 3.0
