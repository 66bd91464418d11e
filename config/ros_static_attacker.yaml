# Extra node parameters that keep the attacker (practically) still: its node and its simulated base limited to
# 1 mm/s and 0.001 rad/s (the limits must be > 0). For runs about the formation alone, such as the
# shape-manipulation experiment:
#   formpursuit-launch --commander config/shape_manipulation.yaml --params-file config/ros_static_attacker.yaml
/**/attacker:
  ros__parameters:
    v_max: 0.001
    omega_max: 0.001
/**/sim_bridge:
  ros__parameters:
    attacker_v_max: 0.001
    attacker_omega_max: 0.001
