# ---- common prologue (slurm/_prologue.bash, included by every template) --------------------
set -euo pipefail
SWIMHPC_PROJECT={{project}}    # the jobs' working folder
SWIMHPC_CAMPAIGN={{campaign}}  # the campaign file
SWIMHPC_OUTDIR={{outdir}}      # the results folder: tasks/, index/ and, after merge, cube.nc
SWIMHPC_SCRIPTS={{scripts}}    # these rendered scripts (the chain resubmits itself from here)
SWIMHPC_LOGS={{logs}}          # job logs
export SWIMHPC_PROJECT SWIMHPC_CAMPAIGN SWIMHPC_OUTDIR SWIMHPC_SCRIPTS SWIMHPC_LOGS
cd "$SWIMHPC_PROJECT"
mkdir -p "$SWIMHPC_LOGS"

log() { printf '[%s %s] %s\n' "$(date -u +%FT%TZ)" "${SLURM_JOB_ID:-nojob}" "$*" >&2; }

# environment: modules and the activation line of the site profile ([environment])
{{modules}}
{{activate}}
SWIMHPC=({{swimhpc}})

# threads per task from the allocation (--cpus-per-task); the kernels must not oversubscribe
threads=${SLURM_CPUS_PER_TASK:-1}
export OMP_NUM_THREADS="$threads" NUMBA_NUM_THREADS="$threads"
export MKL_NUM_THREADS="$threads" OPENBLAS_NUM_THREADS="$threads"
# numba's on-disk cache ([environment].numba_cache); shared caches race across nodes, so
# warmup() below fills it once per node (or once, for a shared folder) before the fan-out
export NUMBA_CACHE_DIR={{numba_cache}}

# warmup CAMPAIGN: compile the kernels of every solver the campaign uses, once per node
warmup() {
    log "compiling the kernels (NUMBA_CACHE_DIR=$NUMBA_CACHE_DIR)"
    {{warmup_launch}} "${SWIMHPC[@]}" slurm warmup "$SWIMHPC_CAMPAIGN"
}

# launch CMD...: all tasks of the allocation ([launch].launcher); rank 0 is the master
launch() {
    {{launch}} "$@"
}

# Draining: Slurm sends USR1 to this shell ([chain].signal_lead_s before the walltime, from
# --signal=B:USR1@N, or `scancel --batch --signal=USR1 JOBID`). bash runs a trap only between
# commands, so the runner runs in the background and we wait for it; the trap passes USR1 on
# and the runner stops handing out tasks, lets running ones finish and exits 0.
drained=0
run_pid=
on_usr1() {
    drained=1
    log "USR1: draining (no new tasks; running tasks finish)"
    if [ -n "$run_pid" ]; then kill -USR1 "$run_pid" 2>/dev/null || true; fi
}
trap on_usr1 USR1

# run_bg CMD...: run CMD in the background, wait for it across trapped signals, return its status
run_bg() {
    local rc
    "$@" &
    run_pid=$!
    while :; do
        rc=0
        wait "$run_pid" || rc=$?
        if ! kill -0 "$run_pid" 2>/dev/null; then break; fi
    done
    run_pid=
    return "$rc"
}

# campaign_complete: `swimhpc status --json` says complete
campaign_complete() {
    local json
    json=$("${SWIMHPC[@]}" status --json "$SWIMHPC_CAMPAIGN") || return 1
    printf '%s' "$json" | python3 -c 'import json, sys; sys.exit(0 if json.load(sys.stdin).get("complete") is True else 1)'
}
# ---- end of the common prologue -------------------------------------------------------------
