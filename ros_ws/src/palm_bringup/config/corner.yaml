# Parameters shared by every node of the 'corner' scenario. Each package's own
# config/corner.yaml (if any) is loaded first; this file is loaded after it and wins.
/**:
  ros__parameters:
    use_sim_time: true
# Trials run at 3x real time as on the platform (the corner trials were measured at 3x on the
# loaded 2-core machine: docs/policy.md "Corner trials").
sim_bridge:
  ros__parameters:
    real_time_factor: 3.0
