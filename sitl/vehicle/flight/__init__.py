"""Flight behaviours every multicopter personality shares: hold, take-off, mission runner,
RTL, land, following ground-station targets, the land detector and the geofence, over the
SI tuning (`Tuning`) each personality derives from its own parameters."""
