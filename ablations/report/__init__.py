"""The report of a matrix store: tables, charts, pictures, claims and the web page (build.py)."""
