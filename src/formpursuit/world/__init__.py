"""The model of the world: the paper's equations, each written once.

``dynamics`` (exact double-integrator step, saturation, the wall clamp), ``attacker`` (eq. 1 and its
avoidance weight), ``formation`` (``F(theta, n)``, its Jacobian, the projection of theta), ``control``
(eq. 2 tracking law, eq. 3 negotiation), ``unicycle`` (a differential-drive robot and its heading
controller), ``lab_models`` (the lab's TurtleBot3 bases and motion capture).  Depends on ``settings`` only.
"""
