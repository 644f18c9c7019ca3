#!/bin/bash
# swimhpc job template (c) "chain": a self-resubmitting chain of allocations.
# Each link first queues its successor (`--dependency=afterany:<this job>`, so the successor
# runs whatever happens to this job: drained, timed out, cancelled, node failure) and points
# the merge job at it (`scontrol update ... Dependency=afterok:<successor>`); then it runs the
# campaign until [chain].signal_lead_s before its walltime (USR1 from --signal=B:USR1@N, and
# `swimhpc run --time-limit` as a backstop), drains and exits 0. A link that finds the campaign
# complete (`swimhpc status --json`) exits 0 at once, queuing nothing: the chain ends and the
# merge job runs. At most [chain].max_resubmissions = {{max_resubmissions}} links follow the
# first (the counter is this script's first argument); if the last allowed link ends with the
# campaign incomplete it exits 1, the merge job is dropped, and `swimhpc slurm submit` resumes.
# Rendered by `swimhpc slurm render` from site profile {{profile}}; started by
# `swimhpc slurm submit --kind chain` (or `sbatch --output=LOGS/%x-%j.out chain.sbatch`).
#
# Usage: chain.sbatch [LINK [MERGE_JOB_ID]]   (LINK 0 is the first job)
#
# Headers:
#   --job-name         swimhpc-<campaign>-chain, the same for every link:
#                      `scancel --name=swimhpc-<campaign>-chain` stops the whole chain
#   --nodes, --ntasks-per-node, --cpus-per-task, --time: [job] of the profile, per link
#   --signal=B:USR1@N  N = [chain].signal_lead_s: drain N s before the walltime (Slurm checks
#                      only periodically: the signal may come some 20-30 s late)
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

link=${1:-0}
merge_job=${2:-}
max_links={{max_resubmissions}}
case "$link" in ''|*[!0-9]*) log "chain.sbatch: LINK must be a number, got '$link'"; exit 2 ;; esac

if campaign_complete; then
    log "chain link $link: the campaign is complete; the chain ends here"
    exit 0
fi

next=
if [ "$link" -lt "$max_links" ]; then
    if next=$(sbatch --parsable --dependency="afterany:$SLURM_JOB_ID" --output={{log_pattern}} \
            "$SWIMHPC_SCRIPTS/chain.sbatch" "$((link + 1))" "$merge_job"); then
        next=${next%%;*}
        log "chain link $link: queued link $((link + 1)) as job $next (afterany:$SLURM_JOB_ID)"
    else  # e.g. a limit on queued jobs: this link still works, and ends the chain
        next=
        log "chain link $link: could not queue a successor; this link is the last"
    fi
    if [ -n "$next" ] && [ -n "$merge_job" ]; then
        if scontrol update JobId="$merge_job" Dependency="afterok:$next"; then
            log "merge job $merge_job now waits for job $next (afterok)"
        else
            log "could not point merge job $merge_job at job $next (cancelled?): merge by hand"
        fi
    fi
else
    log "chain link $link is the last one allowed ([chain].max_resubmissions = $max_links)"
fi

warmup
# backstop for a late USR1: stop handing out tasks when the signal is due. A USR1 that came
# before the run starts (Slurm may send it up to a minute early) does not stop this link from
# starting: it dispatches for $DRAIN_GRACE_S s at least, so that every link makes progress
remaining=$(time_left_s)
log "chain link $link: running on $SLURM_NTASKS ranks (time limit ${remaining} s)"
rc=0
run_step || rc=$?
log "chain link $link: swimhpc run exited with status $rc (drained: $drained)"
if [ "$rc" -ne 0 ]; then exit "$rc"; fi
if campaign_complete; then
    log "chain link $link: the campaign is complete"
    exit 0
fi
if [ -z "$next" ]; then
    log "chain link $link: campaign incomplete and no resubmission left; run" \
        "'swimhpc slurm submit' again to resume"
    exit 1
fi
exit 0
