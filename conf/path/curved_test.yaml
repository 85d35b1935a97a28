# @package env.path
# The standard curved test path (`path=curved_test`): every ship follows the same four legs, turning
# +45, -90 and +45 deg, each corner rounded by a 2 km arc (every vessel, the tanker included, can
# hold it at speed). Start near the first leg as for any path (env.start_*).
kind: waypoints
waypoints: [[0.0, 0.0], [5000.0, 0.0], [8500.0, 3500.0], [12000.0, 0.0], [17000.0, 0.0]]
turn_radius: 2000.0
