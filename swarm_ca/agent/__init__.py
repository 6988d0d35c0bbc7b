"""The decentralised shell: one agent process per aircraft."""
