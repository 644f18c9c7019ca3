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
