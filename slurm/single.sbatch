#!/bin/bash
# swimhpc job template (a) "single": one allocation runs the whole campaign.
# Rendered by `swimhpc slurm render` from site profile {{profile}}; edit the profile (or
# slurm/single.sbatch), not the rendered copy. Submit with `swimhpc slurm submit --kind single`
# (which also queues the merge job) or `sbatch --output=LOGS/%x-%j.out single.sbatch`.
#
# Headers:
#   --job-name         swimhpc-<campaign>-single (`scancel --name=...` cancels it)
#   --nodes            [job].nodes of the profile
#   --ntasks-per-node  [job].ntasks_per_node: MPI ranks per node; rank 0 is the master, the
#                      others are workers (so at least 2 ranks in all)
#   --cpus-per-task    [job].cpus_per_task: threads of each rank (OMP/NUMBA_NUM_THREADS)
#   --time             [job].time: the walltime
#   --signal=B:USR1@N  N = [chain].signal_lead_s: the batch shell gets USR1 N s before the
#                      walltime and the runner drains (stops handing out tasks, exits 0);
#                      the job then exits 3 if tasks are left (so the merge job is dropped):
#                      submit again (or use the chain) to finish the rest. A drain signal
#                      that arrives before the run starts stops it from starting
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

warmup
rc=0
if [ "$drained" -eq 1 ]; then
    log "drained before the run started: not starting it"
else
    log "running $SWIMHPC_CAMPAIGN on $SLURM_NTASKS ranks"
    run_step || rc=$?
    log "swimhpc run exited with status $rc (drained: $drained)"
fi
if [ "$rc" -ne 0 ]; then exit "$rc"; fi
if ! campaign_complete; then
    # exit non-zero so that the merge job (afterok) is dropped; the ledger is consistent
    log "the campaign is not complete: submit again (any kind) to resume"
    exit 3
fi
exit 0
