"""The ROS-free models the whole graph shares: the REMUS 100 (:mod:`~auv_model.remus100`), the state layout
(:mod:`~auv_model.state`), the model terms (:mod:`~auv_model.terms`), the hull (:mod:`~auv_model.hull`) and
the obstacles (:mod:`~auv_model.world`). The simulator, the sonar, the guidance, the controller and the report
stand side by side above it; it imports none of them, nor rclpy, nor numba."""
