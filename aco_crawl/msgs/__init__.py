"""Message adapters: ROS messages to and from the cores' plain values (no node, no spin)."""
