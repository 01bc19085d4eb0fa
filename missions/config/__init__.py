"""Mission files: the kinematic, flight and plan schemas, read through one TOML reader."""
