"""Our JSBSim aircraft: the model data (one folder per model, e.g. ``quadplane/``) and the wrapper
that flies it (:mod:`sim.aircraft.model`)."""

from sim.aircraft.model import MODELS_DIR, Aircraft, AircraftState, InitialConditions, available_models

__all__ = ["MODELS_DIR", "Aircraft", "AircraftState", "InitialConditions", "available_models"]
