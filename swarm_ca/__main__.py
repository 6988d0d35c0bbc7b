"""``python -m swarm_ca`` runs the command-line interface."""

from swarm_ca.cli import main

raise SystemExit(main())
