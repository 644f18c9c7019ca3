#!/bin/bash
# swimhpc job template (e) "deps": the dependency stage (sedimentation) of a campaign, run
# once, before the job array: `swimhpc slurm submit --kind array` queues it first and the array
# with `--dependency=afterok:<this job>`, so no shard runs (or waits for) a sedimentation task.
# Its exit status says whether the stage is complete, from the results (`swimhpc status
# --stage sedimentation`): 0 when it is, 3 when tasks are left (then the array and the merge
# job are dropped; submit again). A drain signal that arrives before the run starts stops it
# from starting.
# Rendered by `swimhpc slurm render` from site profile {{profile}}.
#
# Headers:
#   --job-name         swimhpc-<campaign>-deps
#   --nodes, --ntasks-per-node, --cpus-per-task, --time: [job] of the profile
#   --signal=B:USR1@N  N = [chain].signal_lead_s: the runner drains before the walltime
#   and, only where the profile sets them: --partition, --account, --qos, --constraint,
#   --mem and the [job].extra_sbatch lines.
#SBATCH --job-name={{job_name}}
#SBATCH --nodes={{nodes}}
#SBATCH --ntasks-per-node={{ntasks_per_node}}
#SBATCH --cpus-per-task={{cpus_per_task}}
#SBATCH --time={{time}}
#SBATCH --signal=B:USR1@{{signal_lead_s}}
{{sbatch_site}}

{{include _prologue.bash}}

stage={{dependency_stage}}
warmup
rc=0
if [ "$drained" -eq 1 ]; then
    log "drained before the $stage stage started: not starting it"
else
    log "running the $stage stage of $SWIMHPC_CAMPAIGN on $SLURM_NTASKS ranks"
    run_step --stage "$stage" || rc=$?
    log "swimhpc run exited with status $rc (drained: $drained)"
fi
if [ "$rc" -ne 0 ]; then exit "$rc"; fi
if ! selection_complete --stage "$stage"; then
    # exit non-zero so that the array and the merge job (afterok) are dropped
    log "the $stage stage is not complete: submit again to resume"
    exit 3
fi
log "the $stage stage is complete"
exit 0
