"""Studies beside the robot: plug-ins that use decentral's runner on other tasks."""
