"""How large a model file may be: what the YAML reader and the cache's look-up by a file's
bytes both hold to (this module imports nothing, so a cache hit need not load YAML)."""

#: Largest model file accepted, in bytes.
MAX_FILE_BYTES = 2_000_000
