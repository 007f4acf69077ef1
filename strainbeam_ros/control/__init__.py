"""Example control laws for controller-in-the-loop runs (pure: no ROS, no time loop)."""
