#!/bin/bash
# swimhpc job template (e) "deps": the dependency stage (sedimentation) of a campaign, run
# once, before the job array: `swimhpc slurm submit --kind array` queues it first and the array
# with `--dependency=afterok:<this job>`, so no shard runs (or waits for) a sedimentation task.
# Its exit status says whether the stage is complete, from the results (`swimhpc status
# --stage sedimentation`): 0 when it is, 3 when tasks are left (then the array and the merge
# job are dropped; submit again). A drain signal that arrives before the run starts stops it
# from starting.
# Rendered by `swimhpc slurm render` from site profile generic.
#
# Headers:
#   --job-name         swimhpc-<campaign>-deps
#   --nodes, --ntasks-per-node, --cpus-per-task, --time: [job] of the profile
#   --signal=B:USR1@N  N = [chain].signal_lead_s: the runner drains before the walltime
#   and, only where the profile sets them: --partition, --account, --qos, --constraint,
#   --mem and the [job].extra_sbatch lines.
#SBATCH --job-name=swimhpc-quickstart-deps
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=16
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --signal=B:USR1@300

# ---- common prologue (slurm/_prologue.bash, included by every template) --------------------
set -euo pipefail
# a USR1 (drain request) that comes during the prologue, before on_usr1 below is in place,
# is remembered here instead of killing this shell (Slurm may send it right at the start)
drained=0
trap 'drained=1' USR1
SWIMHPC_PROJECT='/fake/My Project/it'"'"'s "quoted" $HOME `x`'    # the jobs' working folder
SWIMHPC_CAMPAIGN='/fake/My Project/it'"'"'s "quoted" $HOME `x`/campaigns/quickstart.toml'  # the campaign file
SWIMHPC_OUTDIR='/fake/My Project/it'"'"'s "quoted" $HOME `x`/runs/quick start'      # the results folder: shards/, store/ and, after merge, cube.nc
SWIMHPC_SCRIPTS='/fake/My Project/it'"'"'s "quoted" $HOME `x`/runs/quick start/slurm'    # these rendered scripts (the chain resubmits itself from here)
SWIMHPC_LOGS='/fake/My Project/it'"'"'s "quoted" $HOME `x`/runs/quick start/slurm/logs'          # job logs
export SWIMHPC_PROJECT SWIMHPC_CAMPAIGN SWIMHPC_OUTDIR SWIMHPC_SCRIPTS SWIMHPC_LOGS
cd "$SWIMHPC_PROJECT"
mkdir -p "$SWIMHPC_LOGS"

log() { printf '[%s %s] %s\n' "$(date -u +%FT%TZ)" "${SLURM_JOB_ID:-nojob}" "$*" >&2; }

# ---- stale MPICH shared memory (slurm/_mpich_shm.bash, included by the prologue) ------------
# MPICH (the mpich wheel's 5.x; MPICH >= 4.2 in general) names the shared-memory segment of
# the ranks of a node after the PMI name of the job step: under `srun --mpi=pmi2` that is
# /dev/shm/mpich_shm_<h>_<node> (and mpich_vci_<h>_<node>) with <h> the 32-bit FNV-1a hash of
# "JOBID.STEPID" in hex. A step that is killed (scancel, walltime, a node problem) leaves its
# segment behind. A later step with the same JOBID.STEPID (job ids start again at 1 when a
# cluster's state is reset, and wrap at MaxJobId) finds the file, takes it for the segment
# of a live peer, and every rank waits in MPI_Init forever. Nothing else can use the names of
# this job's steps, so removing them before any step starts is safe.

# mpich_shm_hash TEXT: the 32-bit FNV-1a hash of TEXT (ASCII) in lower-case hex, as MPICH's
# HASH_FNV (uthash) computes it
mpich_shm_hash() {
    local text=$1 h=2166136261 i c
    for ((i = 0; i < ${#text}; i++)); do
        printf -v c '%d' "'${text:i:1}"
        h=$(( ((h ^ c) * 16777619) & 0xffffffff ))
    done
    printf '%x' "$h"
}

# clear_stale_mpich_shm [STEPS]: remove the segments of steps 0..STEPS-1 (default 64) of
# this job ($SLURM_JOB_ID) on this node; says how many it removed
clear_stale_mpich_shm() {
    local steps=${1:-64} step h f n=0
    [ -n "${SLURM_JOB_ID:-}" ] && [ -d /dev/shm ] || return 0
    for ((step = 0; step < steps; step++)); do
        h=$(mpich_shm_hash "$SLURM_JOB_ID.$step")
        for f in /dev/shm/mpich_shm_"$h"_* /dev/shm/mpich_vci_"$h"_*; do
            if [ -e "$f" ] && rm -f -- "$f"; then
                n=$((n + 1))
            fi
        done
    done
    if [ "$n" -gt 0 ]; then
        printf '[%s %s] removed %d stale MPICH shared-memory segment(s) of job %s on %s\n' \
            "$(date -u +%FT%TZ)" "$SLURM_JOB_ID" "$n" "$SLURM_JOB_ID" "$(hostname -s)" >&2
    fi
    return 0
}

# clear_stale_mpich_shm_all_nodes: the same on every node of the allocation: here in the
# batch shell for a one-node job, else in one extra step with a task per node (and, if that
# step fails, at least on this first node)
clear_stale_mpich_shm_all_nodes() {
    if [ "${SLURM_JOB_NUM_NODES:-1}" -le 1 ]; then
        clear_stale_mpich_shm
    elif ! srun --nodes="$SLURM_JOB_NUM_NODES" --ntasks="$SLURM_JOB_NUM_NODES" \
            --ntasks-per-node=1 --cpus-per-task=1 bash -c \
            "$(declare -f mpich_shm_hash clear_stale_mpich_shm); clear_stale_mpich_shm"; then
        log "could not clear stale MPICH segments on every node (continuing)"
        clear_stale_mpich_shm
    fi
}
# ---- end of slurm/_mpich_shm.bash ------------------------------------------------------------
# before any step starts: a segment a killed job with this job id left would hang MPI_Init;
# on the way out: what a step killed in this job left (a hard scancel skips this; the next
# job with this id removes it)
clear_stale_mpich_shm_all_nodes
trap clear_stale_mpich_shm EXIT

# environment: modules and the activation line of the site profile ([environment])
source "$SWIMHPC_PROJECT/.venv/bin/activate"
SWIMHPC=(swimhpc)

# threads per task from the allocation (--cpus-per-task); the kernels must not oversubscribe
threads=${SLURM_CPUS_PER_TASK:-1}
export OMP_NUM_THREADS="$threads" NUMBA_NUM_THREADS="$threads"
export MKL_NUM_THREADS="$threads" OPENBLAS_NUM_THREADS="$threads"
# numba's on-disk cache ([environment].numba_cache); shared caches race across nodes, so
# warmup() below fills it once per node (or once, for a shared folder) before the fan-out
export NUMBA_CACHE_DIR="${TMPDIR:-/tmp}/swimhpc-numba-${USER:-$(id -u)}"

# warmup CAMPAIGN: compile the kernels of every solver the campaign uses, once per node
warmup() {
    log "compiling the kernels (NUMBA_CACHE_DIR=$NUMBA_CACHE_DIR)"
    srun --nodes="$SLURM_JOB_NUM_NODES" --ntasks="$SLURM_JOB_NUM_NODES" --ntasks-per-node=1 --cpus-per-task="$threads" "${SWIMHPC[@]}" slurm warmup "$SWIMHPC_CAMPAIGN"
}

# the launcher of all tasks of the allocation ([launch].launcher); rank 0 is the master.
# An array, not a function: run_bg must start the launcher itself (a function would run in
# a background subshell, which is what would get the USR1)
LAUNCH=(srun --mpi=pmi2 --kill-on-bad-exit=1 --cpus-per-task="$threads" --ntasks="$SLURM_NTASKS")
# ... and every rank starts with USR1 ignored (an ignored signal stays ignored across exec):
# a USR1 that comes before the runner has installed its handler, or after it has put the old
# one back on its way out, is then harmless instead of killing that rank
RANK=(bash -c 'trap "" USR1; exec "$@"' swimhpc-rank)

# Draining: Slurm sends USR1 to this shell ([chain].signal_lead_s before the walltime, from
# --signal=B:USR1@N, which Slurm may send up to a minute early; or by hand with
# `scancel --batch --signal=USR1 JOBID`). bash runs a trap only between commands, so the runner
# runs in the background and we wait for it; the trap passes USR1 on (srun forwards it to the
# ranks) and the runner stops handing out tasks, lets running ones finish and exits 0.
# The ranks ignore USR1 until the runner's handler is in place (see RANK above), so a signal
# passed on too early would be lost: it reaches a runner only once that has run DRAIN_GRACE_S
# seconds (a signal that came earlier is passed on then), and every job dispatches for at
# least that long.
DRAIN_GRACE_S=${SWIMHPC_DRAIN_GRACE_S:-10}
run_pid=
run_started=0
pass_usr1() {  # pass_usr1: USR1 to the runner now, or once it is DRAIN_GRACE_S old
    local pid=$run_pid age=$(( SECONDS - run_started ))
    if [ "$age" -ge "$DRAIN_GRACE_S" ]; then
        kill -USR1 "$pid" 2>/dev/null || true
    else
        ( sleep "$(( DRAIN_GRACE_S - age ))"; kill -USR1 "$pid" 2>/dev/null || true ) &
    fi
}
on_usr1() {
    drained=1
    log "USR1: draining (no new tasks; running tasks finish)"
    if [ -n "$run_pid" ]; then pass_usr1; fi
}
trap on_usr1 USR1
if [ "$drained" -eq 1 ]; then log "USR1 (during the prologue): draining"; fi

# run_bg CMD...: run CMD in the background, wait for it across trapped signals, return its
# status; a runner killed by USR1 (status 138, which RANK should prevent) after a drain
# request counts as drained (results are written atomically: nothing is lost but the tasks
# it was running)
run_bg() {
    local rc
    "$@" &
    run_pid=$!
    run_started=$SECONDS
    if [ "$drained" -eq 1 ]; then pass_usr1; fi
    while :; do
        rc=0
        wait "$run_pid" || rc=$?
        if ! kill -0 "$run_pid" 2>/dev/null; then break; fi
    done
    run_pid=
    if [ "$rc" -eq 138 ] && [ "$drained" -eq 1 ]; then
        log "the runner ended on USR1 (status 138) while draining: counted as drained"
        rc=0
    fi
    return "$rc"
}

# run_step [--shard I/N | --stage S]: the job's `swimhpc run` on all its ranks (run_bg, with
# the time limits as they stand when it starts), launched again when it died in start-up:
# a step across nodes now and then dies in MPI_Init a few seconds in (Slurm's pmi2 plugin,
# docs/slurm.md "Known problems"). The runner writes the start-up file once every rank is up
# (MPI_Init and a barrier), before it hands out any task: a step that failed without it has
# dispatched nothing, so launching it again loses and repeats nothing. At most
# [launch].start_retries more launches; never after a drain request. Returns the last status.
START_RETRIES=1
run_step() {
    local rc try=0 up="$SWIMHPC_LOGS/.started-${SLURM_JOB_ID:-nojob}"
    while :; do
        rm -f -- "$up"
        rc=0
        run_bg "${LAUNCH[@]}" "${RANK[@]}" "${SWIMHPC[@]}" run "$SWIMHPC_CAMPAIGN" "$@" \
            --time-limit "$(time_left_s)" --walltime-left "$(walltime_left_s)" \
            --started-file "$up" "${RUN_OPTS[@]}" || rc=$?
        if [ "$rc" -eq 0 ] || [ -e "$up" ] || [ "$drained" -eq 1 ] \
                || [ "$try" -ge "$START_RETRIES" ]; then
            break
        fi
        try=$((try + 1))
        log "the step died in start-up (status $rc) before every rank was up: it dispatched" \
            "nothing; launching it again (retry $try of $START_RETRIES)"
        clear_stale_mpich_shm_all_nodes  # the dead step's segments
    done
    if [ "$rc" -ne 0 ] && [ ! -e "$up" ] && [ "$drained" -eq 0 ]; then
        log "the step died in start-up (status $rc) on each of its $((try + 1)) launch(es)"
    fi
    rm -f -- "$up"
    return "$rc"
}

# selection_complete [--shard I/N | --stage S]: `swimhpc status --json` says that this part of
# the campaign (all of it without arguments) has nothing left to run: from the results on
# disk, whatever signal the job got. A job's exit status is this answer, so that the merge
# job (afterok) runs exactly when the campaign is complete.
selection_complete() {
    local json
    json=$("${SWIMHPC[@]}" status --json "$@" "$SWIMHPC_CAMPAIGN") || return 1
    printf '%s' "$json" | python3 -c 'import json, sys; sys.exit(0 if json.load(sys.stdin).get("complete") is True else 1)'
}
campaign_complete() { selection_complete; }

# options of every `swimhpc run` of the job ([run] of the profile: --task-timeout ...)
RUN_OPTS=()

# walltime_left_s: seconds until the walltime ends (`swimhpc run --walltime-left`: a task
# predicted to take longer is started only if its solver can checkpoint)
walltime_left_s() {
    local left=$(( 7200 - SECONDS ))
    if [ "$left" -lt 1 ]; then left=1; fi
    echo "$left"
}

# time_left_s: seconds until the drain is due (the walltime less [chain].signal_lead_s), at
# least 1: `swimhpc run --time-limit`, a backstop for a late USR1
time_left_s() {
    local left=$(( 7200 - 300 - SECONDS ))
    if [ "$left" -lt 1 ]; then left=1; fi
    echo "$left"
}
# ---- end of the common prologue -------------------------------------------------------------

stage=sedimentation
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
