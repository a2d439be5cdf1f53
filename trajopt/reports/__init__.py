"""What a user reads about a trajectory: plan files, the 3-D viewer, Markdown tables, analysis views."""
