"""The centralised shell: the ground-station process."""
