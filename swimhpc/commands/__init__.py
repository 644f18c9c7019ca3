"""Sub-commands of the ``swimhpc`` CLI, one module per group."""
