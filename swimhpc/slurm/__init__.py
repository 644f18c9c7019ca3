"""Slurm job templates for campaigns: site profiles, rendering and submission.

- :mod:`swimhpc.slurm.profile` reads a site profile (TOML) into a frozen
  :class:`~swimhpc.slurm.profile.SiteProfile`, or raises :class:`ProfileError` naming the key.
- :mod:`swimhpc.slurm.render` fills the bash templates of the repository's ``slurm/`` folder
  (every path and value shell-quoted) and writes them atomically.
- :mod:`swimhpc.slurm.submit` submits them with ``sbatch --parsable``.

See ``docs/slurm.md``.
"""

from swimhpc.slurm.profile import ProfileError, SiteProfile, load_profile

__all__ = ["ProfileError", "SiteProfile", "load_profile"]
