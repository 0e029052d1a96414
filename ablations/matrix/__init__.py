"""The matrix: its file's schema, the parsed matrix, the plan of runs and its estimate."""
