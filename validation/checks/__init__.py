"""FEM-against-ROM checks as tasks: stepwise frequency sweeps (``sweep``), the rate response against FEM orbits (``rate``), the mode-matching bias (``tune``)."""
