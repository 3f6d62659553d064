# Parameters shared by every node of the 'platform' scenario. Each package's own
# config/platform.yaml (if any) is loaded first; this file is loaded after it and wins.
# The real-time factor is the simulator's own default (sim_bridge real_time_factor, 8x).
/**:
  ros__parameters:
    use_sim_time: true
