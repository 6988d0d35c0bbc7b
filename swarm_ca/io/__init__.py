"""The shared I/O layer that both shells use: bus messages, bus adapters, the autopilot link."""
