#!/bin/bash
# Smoke test of a cluster started by .ci/slurm/start.sh PREFIX:
# --wrap job, srun with 3 tasks, 3-element array, afterany dependency,
# USR1 delivered via scancel --signal --batch and via --signal=B:USR1@N.
# Every wait is bounded. Exits non-zero with a message on the first failure.
# shellcheck disable=SC2016  # job scripts are meant to expand in the job
set -euo pipefail

me="slurm/smoke.sh"
log() { echo "$me: $*" >&2; }
die() { echo "$me: FAIL: $*" >&2; exit 1; }

[ $# -eq 1 ] && [ -n "$1" ] || die "usage: smoke.sh PREFIX"
[ -d "$1" ] || die "no such PREFIX: $1"
P=$(cd "$1" && pwd -P)
export SLURM_CONF=$P/etc/slurm.conf
[ -f "$SLURM_CONF" ] || die "$SLURM_CONF missing; run start.sh $P first"
T=${SLURMCI_SMOKE_TIMEOUT:-60}   # per-job wait bound, seconds

W=$P/smoke
rm -rf "$W"; mkdir -p "$W"
cd "$W"

timeout 10 sinfo -h -o '%a %T' | grep -q '^up idle' || die "cluster not up/idle: $(timeout 10 sinfo 2>&1 || true)"

show_fail() {   # dump what we know about job $1
    { echo "---- scontrol show job $1"; timeout 10 scontrol show job "$1" 2>&1 || true
      for f in "$W"/*; do [ -f "$f" ] && { echo "---- $f"; cat "$f"; }; done; } >&2
}
jobfield() {    # jobfield ID FIELD -> value from `scontrol show job -o`
    timeout 10 scontrol show job -o "$1" | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n1
}
wait_done() {   # wait_done ID... : bounded wait until no longer queued/running
    local end=$(( $(date +%s) + T )) id st
    for id in "$@"; do
        while :; do
            st=$(jobfield "$id" JobState || true)
            case "$st" in PENDING|RUNNING|CONFIGURING|COMPLETING|SUSPENDED|"") ;; *) break ;; esac
            if [ "$(date +%s)" -ge "$end" ]; then
                show_fail "$id"; timeout 10 scancel "$id" || true
                die "job $id still '$st' after ${T}s"
            fi
            sleep 0.5
        done
    done
}
expect_state() { # expect_state ID STATE [EXITCODE]
    local st ec
    st=$(jobfield "$1" JobState); ec=$(jobfield "$1" ExitCode)
    [ "$st" = "$2" ] || { show_fail "$1"; die "job $1: JobState=$st, expected $2"; }
    [ -z "${3:-}" ] || [ "$ec" = "$3" ] || { show_fail "$1"; die "job $1: ExitCode=$ec, expected $3"; }
}
submit() { timeout 20 sbatch --parsable "$@" | cut -d';' -f1; }

t0=$(date +%s)

# 1. trivial --wrap job (runs under /bin/sh), sbatch --wait ------------------
log "1/6 sbatch --wait --wrap hostname"
rc=0; timeout "$T" sbatch --wait -t 1 -J smoke-wrap -o "$W/wrap.out" --wrap 'hostname; echo "sh ok $SLURM_JOB_ID"' >"$W/wrap.sbatch" 2>&1 || rc=$?
[ $rc = 0 ] || { cat "$W/wrap.sbatch" >&2; die "sbatch --wait --wrap exited $rc (124 = timeout)"; }
grep -qx "$(hostname)" "$W/wrap.out" || die "wrap.out lacks hostname: $(cat "$W/wrap.out")"
grep -q '^sh ok [0-9]' "$W/wrap.out" || die "wrap.out lacks 'sh ok': $(cat "$W/wrap.out")"
jid=$(sed -n 's/^Submitted batch job \([0-9]*\).*/\1/p' "$W/wrap.sbatch")
expect_state "$jid" COMPLETED 0:0

# 2. srun with 3 tasks inside a job (needs the advertised CPUs) --------------
log "2/6 srun -n 3 inside sbatch"
rc=0; timeout "$T" sbatch --wait -t 1 -n 3 -J smoke-srun -o "$W/srun.out" --wrap 'srun -n 3 --mpi=pmi2 sh -c "echo rank \$SLURM_PROCID"' >/dev/null 2>"$W/srun.err" || rc=$?
[ $rc = 0 ] || { cat "$W/srun.err" "$W/srun.out" >&2; die "srun job exited $rc"; }
[ "$(grep -c '^rank [012]$' "$W/srun.out")" = 3 ] || die "srun.out: expected ranks 0..2, got: $(cat "$W/srun.out")"

# 3. job array of 3 ---------------------------------------------------------
log "3/6 job array 0-2"
aid=$(submit -t 1 -J smoke-array --array=0-2 -o "$W/array_%A_%a.out" --wrap 'echo "task $SLURM_ARRAY_TASK_ID of $SLURM_ARRAY_JOB_ID"')
[[ $aid =~ ^[0-9]+$ ]] || die "array submit failed: '$aid'"
wait_done "${aid}_0" "${aid}_1" "${aid}_2"
for i in 0 1 2; do
    f=$W/array_${aid}_$i.out
    [ -f "$f" ] || die "missing $f"
    grep -qx "task $i of $aid" "$f" || die "$f: $(cat "$f")"
    expect_state "${aid}_$i" COMPLETED 0:0
done

# 4. afterany dependency (first job fails on purpose) ----------------------
log "4/6 --dependency=afterany"
a=$(submit -t 1 -J smoke-depA -o "$W/depA.out" --wrap 'sleep 2; echo A > depA.flag; exit 3')
b=$(submit -t 1 -J smoke-depB -o "$W/depB.out" --dependency=afterany:"$a" --wrap 'test -f depA.flag && echo "B after A"')
[[ $a =~ ^[0-9]+$ && $b =~ ^[0-9]+$ ]] || die "dependency submit failed: '$a' '$b'"
sleep 0.5
stB=$(jobfield "$b" JobState); rsB=$(jobfield "$b" Reason)
[ "$stB" = PENDING ] || [ "$(jobfield "$a" JobState)" != RUNNING ] || die "job $b is $stB while $a still runs"
wait_done "$a" "$b"
expect_state "$a" FAILED 3:0
expect_state "$b" COMPLETED 0:0
grep -qx 'B after A' "$W/depB.out" || die "depB.out: $(cat "$W/depB.out")"
log "    (B waited with Reason=$rsB)"

# 5/6. USR1 trapped by a bash batch script ---------------------------------
cat >"$W/trap.sh" <<'SH'
#!/bin/bash
set -u
trap 'echo "got USR1 at $SECONDS s"; kill "$child" 2>/dev/null; exit 0' USR1
echo "started $SLURM_JOB_ID"
sleep 300 & child=$!
wait "$child"
echo "no signal"; exit 1
SH
log "5/6 scancel --signal=USR1 --batch"
s1=$(submit -t 2 -J smoke-usr1 -o "$W/usr1.out" "$W/trap.sh")
# 6: Slurm checks warn times only every ~30 s, so with -t 1 and @50 the
# signal arrives 10..~40 s after start; run it concurrently with test 5.
log "6/6 --signal=B:USR1@50 (may take ~40 s)"
s2=$(submit -t 1 --signal=B:USR1@50 -J smoke-sigopt -o "$W/sigopt.out" "$W/trap.sh")
[[ $s1 =~ ^[0-9]+$ && $s2 =~ ^[0-9]+$ ]] || die "signal submit failed: '$s1' '$s2'"
end=$(( $(date +%s) + T ))
until grep -q '^started' "$W/usr1.out" 2>/dev/null; do
    [ "$(date +%s)" -lt "$end" ] || { show_fail "$s1"; die "job $s1 did not start"; }
    sleep 0.2
done
timeout 10 scancel --signal=USR1 --batch "$s1" || die "scancel --signal=USR1 --batch $s1 failed"
wait_done "$s1"
grep -q '^got USR1' "$W/usr1.out" || { show_fail "$s1"; die "job $s1 did not trap USR1"; }
expect_state "$s1" COMPLETED 0:0
wait_done "$s2"
grep -q '^got USR1' "$W/sigopt.out" || { show_fail "$s2"; die "job $s2 did not get USR1 from --signal=B:USR1@50"; }
expect_state "$s2" COMPLETED 0:0
log "    $(grep '^got' "$W/sigopt.out") ($s2)"

# jobcomp file records the finished jobs
grep -q "JobId=$s2 " "$P/log/jobcomp.txt" || die "job $s2 missing from $P/log/jobcomp.txt"

log "all smoke tests passed in $(( $(date +%s) - t0 )) s"
