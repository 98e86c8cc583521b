"""What a controller sees and sends: agents, observation sets, the controller interface."""
