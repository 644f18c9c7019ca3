#!/bin/bash
# swimhpc job template (b) "array": a job array; array job i runs the deterministic shards
# i, i + {{array_size}}, i + 2*{{array_size}}, ... (< {{shards}}) of the pending tasks
# (`swimhpc run --shard I/N`). The array has at most [array].max_array_size jobs, so indices
# stay below the site's MaxArraySize; more shards than that are folded.
# Rendered by `swimhpc slurm render` from site profile {{profile}}. Submit with
# `swimhpc slurm submit --kind array` (which also queues the merge job after the array).
#
# Headers:
#   --job-name         swimhpc-<campaign>-array
#   --array=0-LAST     {{array_size}} array jobs ([array].shards, capped by
#                      [array].max_array_size; %K = [array].throttle, at most K at once)
#   --nodes, --ntasks-per-node, --cpus-per-task, --time: [job] of the profile, per array job
#   --signal=B:USR1@N  N = [chain].signal_lead_s: the runner drains before the walltime; the
#                      array job then exits 3 (the merge job is dropped) and a later
#                      submission (any kind) of the campaign finishes the rest
#   and, only where the profile sets them: --partition, --account, --qos, --constraint,
#   --mem and the [job].extra_sbatch lines.
#SBATCH --job-name={{job_name}}
#SBATCH --array=0-{{array_last}}{{array_throttle}}
#SBATCH --nodes={{nodes}}
#SBATCH --ntasks-per-node={{ntasks_per_node}}
#SBATCH --cpus-per-task={{cpus_per_task}}
#SBATCH --time={{time}}
#SBATCH --signal=B:USR1@{{signal_lead_s}}
{{sbatch_site}}

{{include _prologue.bash}}

index=${SLURM_ARRAY_TASK_ID:?array.sbatch runs as a job array (sbatch --array)}
shards={{shards}}
width={{array_size}}
warmup
rc=0
for (( shard = index; shard < shards; shard += width )); do
    log "shard $shard/$shards on $SLURM_NTASKS ranks"
    run_bg "${LAUNCH[@]}" "${RANK[@]}" "${SWIMHPC[@]}" run "$SWIMHPC_CAMPAIGN" --shard "$shard/$shards" || rc=$?
    if [ "$rc" -ne 0 ] || [ "$drained" -eq 1 ]; then break; fi
done
log "array job $index done with status $rc (drained: $drained)"
if [ "$rc" -eq 0 ] && [ "$drained" -eq 1 ]; then
    # shards left unfinished: exit non-zero so that the merge job (afterok) is dropped
    log "drained before its shards were done: submit again (any kind) to finish them"
    exit 3
fi
exit "$rc"
