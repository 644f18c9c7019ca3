"""Result files: the only package that writes results to disk."""
