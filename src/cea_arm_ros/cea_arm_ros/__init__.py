"""What every cea-arm node shares: node main and clean exit, polled subscriptions, processes and ROS domains."""
