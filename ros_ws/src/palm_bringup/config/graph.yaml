# The node graph of each scenario, in start order, and what proves each node is up.
nodes:
  sim:
    package: sim_bridge
    executable: sim_bridge
    name: sim_bridge
    ready_topics: [/clock, /joint_states, /odom, /robot_description]
    ready_services: [/sim/reset]
  controller:
    package: refining_policy
    executable: controller
    name: controller
    ready_topics: [/controller/status]
  planner:
    package: palm_planner
    executable: palm_planner
    name: palm_planner
    ready_services: [/plan_pickup]
  policy:
    package: refining_policy
    executable: refining_policy
    name: refining_policy
    ready_topics: [/refining_policy/state]
    ready_services: [/refining_policy/start, /refining_policy/cancel]
scenarios:
  corner: [sim, controller, planner, policy]
  platform: [sim, controller, policy]
