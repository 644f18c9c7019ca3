#!/bin/bash
# swimhpc job template (b) "array": a job array; array job i runs the deterministic shards
# i, i + {{array_size}}, i + 2*{{array_size}}, ... (< {{shards}}) of the pending shaking tasks
# (`swimhpc run --shard I/N`). The array has at most [array].max_array_size jobs, so indices
# stay below the site's MaxArraySize; more shards than that are folded. The sedimentation
# stage is not run here: `swimhpc slurm submit --kind array` runs it once, in a job of its own
# (deps.sbatch), and queues the array with `--dependency=afterok` on it.
# The exit status of an array job says whether its shards are complete, from the results
# (`swimhpc status --shard`): 0 when they are, 3 when tasks are left (drained, or a dependency
# missing), so the merge job (afterok on the whole array) runs exactly when the campaign is
# complete. A drain signal that arrives before a shard starts stops it from starting.
# Rendered by `swimhpc slurm render` from site profile {{profile}}. Submit with
# `swimhpc slurm submit --kind array` (which also queues the dependency stage and the merge job).
#
# Headers:
#   --job-name         swimhpc-<campaign>-array
#   --array=0-LAST     {{array_size}} array jobs ([array].shards, capped by
#                      [array].max_array_size; %K = [array].throttle, at most K at once)
#   --nodes, --ntasks-per-node, --cpus-per-task, --time: [job] of the profile, per array job
#   --signal=B:USR1@N  N = [chain].signal_lead_s: the runner drains before the walltime; an
#                      array job whose shards are then incomplete exits 3 (the merge job is
#                      dropped) and a later submission (any kind) finishes the rest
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
ran=0
for (( shard = index; shard < shards; shard += width )); do
    if [ "$drained" -eq 1 ]; then
        log "drained before shard $shard/$shards started: not starting it"
        break
    fi
    log "shard $shard/$shards on $SLURM_NTASKS ranks"
    ran=$((ran + 1))
    run_step --shard "$shard/$shards" || rc=$?
    if [ "$rc" -ne 0 ]; then break; fi
done
log "array job $index: $ran shard run(s); swimhpc run exited with status $rc (drained: $drained)"
if [ "$rc" -ne 0 ]; then exit "$rc"; fi
# the exit status is whether this array job's shards are complete, from the results
left=()
for (( shard = index; shard < shards; shard += width )); do
    selection_complete --shard "$shard/$shards" || left+=("$shard")
done
if [ "${#left[@]}" -gt 0 ]; then
    # exit non-zero so that the merge job (afterok) is dropped
    log "array job $index: shards ${left[*]} of $shards are not complete: submit again" \
        "(any kind) to finish them"
    exit 3
fi
log "array job $index: its shards are complete"
exit 0
