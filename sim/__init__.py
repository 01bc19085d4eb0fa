"""JSBSim VTOL quadplane models, simulated vehicle firmware, lockstep worlds and MAVLink endpoints."""
