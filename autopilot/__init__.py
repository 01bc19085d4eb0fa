"""Control laws that turn a guidance velocity into aircraft commands (coordinated turn, TECS,
attitude loops, multicopter and VTOL transition). Pure functions and small steppers; no I/O."""
