"""Command-line tools over finished runs (`python -m tools.NAME ...`): like bench/, they sit above
every other package and may import any of them; nothing imports them."""
