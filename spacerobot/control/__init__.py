"""Control laws, the dead zone, actuation, user controllers and the plug-in protocols."""
