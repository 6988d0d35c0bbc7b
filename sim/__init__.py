"""Simulation for swarm_ca: the thesis's ideal 3-DOF simulation, scenarios, simulated vehicles."""
