#!/bin/bash
# swimhpc job template (d) "merge": merge the results into the cube and plot it.
# `swimhpc slurm submit` queues it with `--dependency=afterok:<job>` on the single job, the
# array, or the chain (each chain link moves the dependency to its successor); it runs only if
# that job succeeded, and is dropped (--kill-on-invalid-dep) if it failed.
# Rendered by `swimhpc slurm render` from site profile {{profile}}.
#
# Headers:
#   --job-name             swimhpc-<campaign>-merge
#   --nodes=1, --ntasks=1  merging is serial
#   --cpus-per-task        [merge].cpus_per_task
#   --time                 [merge].time
#   --kill-on-invalid-dep  cancel this job when its dependency can never be satisfied
#   and, only where the profile sets them: --partition, --account, --qos, --constraint,
#   --mem ([merge].mem) and the [job].extra_sbatch lines.
#SBATCH --job-name={{job_name}}
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task={{cpus_per_task}}
#SBATCH --time={{time}}
#SBATCH --kill-on-invalid-dep=yes
{{sbatch_site}}

{{include _prologue.bash}}

plot={{plot}}
cube=$("${SWIMHPC[@]}" merge "$SWIMHPC_CAMPAIGN" | tail -n 1)
log "merged: $cube"
if [ "$plot" -eq 1 ]; then
    "${SWIMHPC[@]}" plot "$cube" --out "$SWIMHPC_OUTDIR/plots"
    log "plots in $SWIMHPC_OUTDIR/plots"
fi
