# Parameters shared by every node of the 'platform' scenario. Each package's own
# config/platform.yaml (if any) is loaded first; this file is loaded after it and wins.
/**:
  ros__parameters:
    use_sim_time: true
