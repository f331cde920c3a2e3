"""Built-in scenes (TOML files)."""
