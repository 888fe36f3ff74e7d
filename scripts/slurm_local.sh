#!/usr/bin/env bash
# A sharded `twin validate` on a real Slurm, on this machine alone (docs/cluster.md):
#
#   1. installs Debian's/Ubuntu's `slurm-wlm` and `munge` if they are missing (apt-get; root or
#      sudo), and builds `target/release/twin` if it is missing;
#   2. starts munged (unless one answers already), and a single-node Slurm whose controller and
#      only node are localhost with this machine's CPUs: its own slurm.conf, state, spool, logs
#      and pid files in a scratch folder (the system's /etc/slurm is not touched);
#   3. submits the job array with `sbatch --wait` (one task per shard, `--shard auto`, the array
#      1-based so that SLURM_ARRAY_TASK_MIN is used), merges the shards' reports with
#      `twin validate merge`, runs the same seeds unsharded, and compares the two reports
#      without their timings (`wall_time_s`, `mpc_step_us`);
#   4. stops what it started (slurmd, slurmctld, munged) and exits 0 when the merge equals the
#      unsharded run, nonzero otherwise (3: they differ; other: a step failed, its log shown).
#
# Settings (environment): SCENARIO (default tests/fixtures/mixed_verdicts.toml, which gives
# both verdicts), SEEDS (0..12), SHARDS (3), TWIN (target/release/twin), WORK (a new folder
# under /tmp, kept), SLURMCTLD_PORT (6817), SLURMD_PORT (6818), KEEP_WORK=0 to delete WORK.
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
SCENARIO=${SCENARIO:-$ROOT/tests/fixtures/mixed_verdicts.toml}
SEEDS=${SEEDS:-0..12}
SHARDS=${SHARDS:-3}
TWIN=${TWIN:-$ROOT/target/release/twin}
WORK=${WORK:-$(mktemp -d /tmp/twin-slurm.XXXXXX)}
SLURMCTLD_PORT=${SLURMCTLD_PORT:-6817}
SLURMD_PORT=${SLURMD_PORT:-6818}
T0=$(date +%s.%N)

say() { echo "slurm_local: $*" >&2; }
# Seconds from $1 to $2 (date +%s.%N stamps), one decimal.
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
die() {
    say "FAILED: $*"
    for f in "$WORK"/slurmctld.log "$WORK"/slurmd.log; do
        if [ -f "$f" ]; then
            say "--- last lines of $f"
            tail -n 20 "$f" >&2
        fi
    done
    exit 2
}

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null 2>&1 || die "not root and no sudo: Slurm's daemons need root here"
    SUDO="sudo"
fi

# 1. Packages and the binary.
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    command -v apt-get >/dev/null || die "slurm-wlm and munge are missing and there is no apt-get"
    say "installing slurm-wlm and munge"
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
fi
if [ ! -x "$TWIN" ]; then
    say "building $TWIN"
    (cd "$ROOT" && cargo build --release --quiet)
fi
mkdir -p "$WORK"/state "$WORK"/spool "$WORK"/shards
# munged runs as the munge user and must reach its folder inside.
chmod 0755 "$WORK"
say "scratch folder $WORK"

# Stop what this script started, by pid, on any exit.
STARTED=()
cleanup() {
    local rc=$?
    for p in "${STARTED[@]}"; do
        $SUDO kill "$p" 2>/dev/null || true
    done
    # slurmctld saves its state on the way out: wait (at most 15 s) so that the ports are free
    # for the next run.
    for p in "${STARTED[@]}"; do
        for _ in $(seq 150); do $SUDO kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    done
    if [ "${KEEP_WORK:-1}" = 0 ]; then
        rm -rf "$WORK"
    fi
    exit $rc
}
trap cleanup EXIT

# 2. munge: one that answers is used; otherwise start one with its own socket.
if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "munged answers already"
    MUNGE_SOCKET=""
else
    [ -s /etc/munge/munge.key ] || $SUDO mungekey --create --keyfile=/etc/munge/munge.key 2>/dev/null \
        || $SUDO dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    $SUDO chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    $SUDO chmod 0400 /etc/munge/munge.key
    MUNGE_SOCKET=$WORK/munge/munge.socket
    $SUDO mkdir -p "$WORK/munge"
    $SUDO chown munge:munge "$WORK/munge" 2>/dev/null || true
    $SUDO chmod 0755 "$WORK/munge"
    MUNGED=(/usr/sbin/munged --socket="$MUNGE_SOCKET" --pid-file="$WORK/munge/munged.pid"
        --log-file="$WORK/munge/munged.log" --seed-file="$WORK/munge/munged.seed")
    if ! id munge >/dev/null 2>&1; then
        $SUDO "${MUNGED[@]}" --force || die "munged did not start (see $WORK/munge/munged.log)"
    elif [ -z "$SUDO" ]; then
        runuser -u munge -- "${MUNGED[@]}" || die "munged did not start (see $WORK/munge/munged.log)"
    else
        sudo -u munge "${MUNGED[@]}" || die "munged did not start (see $WORK/munge/munged.log)"
    fi
    for _ in $(seq 50); do [ -s "$WORK/munge/munged.pid" ] && break; sleep 0.1; done
    STARTED+=("$(cat "$WORK/munge/munged.pid")")
    munge -S "$MUNGE_SOCKET" -n | unmunge -S "$MUNGE_SOCKET" >/dev/null \
        || die "munged does not answer on $MUNGE_SOCKET"
    say "munged started ($MUNGE_SOCKET)"
fi

# slurm.conf for localhost: the controller and the one node, this machine's CPUs.
HOST=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
AUTH_INFO=""
if [ -n "$MUNGE_SOCKET" ]; then
    AUTH_INFO="AuthInfo=socket=$MUNGE_SOCKET"
fi
export SLURM_CONF=$WORK/slurm.conf
cat >"$SLURM_CONF" <<EOF
# Written by scripts/slurm_local.sh: a one-node cluster on localhost.
ClusterName=twinlocal
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$SLURMCTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
$AUTH_INFO
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
ReturnToService=2
MpiDefault=none
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF

$SUDO env SLURM_CONF="$SLURM_CONF" slurmctld -f "$SLURM_CONF" || die "slurmctld did not start"
for _ in $(seq 100); do [ -s "$WORK/slurmctld.pid" ] && break; sleep 0.1; done
[ -s "$WORK/slurmctld.pid" ] || die "slurmctld wrote no pid file"
STARTED+=("$(cat "$WORK/slurmctld.pid")")
$SUDO env SLURM_CONF="$SLURM_CONF" slurmd -f "$SLURM_CONF" || die "slurmd did not start"
for _ in $(seq 100); do [ -s "$WORK/slurmd.pid" ] && break; sleep 0.1; done
[ -s "$WORK/slurmd.pid" ] || die "slurmd wrote no pid file"
STARTED+=("$(cat "$WORK/slurmd.pid")")
STATE=""
for _ in $(seq 120); do
    STATE=$(sinfo -h -n "$HOST" -o %T 2>/dev/null || true)
    case "$STATE" in idle*) break ;; esac
    sleep 0.5
done
case "$STATE" in idle*) ;; *) die "node $HOST is not idle after 60 s (state '$STATE')" ;; esac
T_UP=$(date +%s.%N)
say "Slurm up: node $HOST, $CPUS CPUs, idle ($(elapsed "$T0" "$T_UP") s)"

# 3. The array: one task per shard, 1-based; exit 1 (some seed failed) is a result, not an
# error of the task.
cat >"$WORK/validate.sbatch" <<EOF
#!/usr/bin/env bash
#SBATCH --job-name=twin-validate
#SBATCH --cpus-per-task=1
#SBATCH --output=$WORK/shards/%a.json
#SBATCH --error=$WORK/shards/%a.err
"$TWIN" validate --scenario "$SCENARIO" --seeds "$SEEDS" --shard auto --jobs 1 --json
rc=\$?
[ \$rc -le 1 ] || exit \$rc
EOF
say "sbatch --wait --array=1-$SHARDS: $SCENARIO, seeds $SEEDS"
if ! JOB=$(sbatch --wait --parsable --array=1-"$SHARDS" "$WORK/validate.sbatch"); then
    cat "$WORK"/shards/*.err >&2 2>/dev/null || true
    die "the job array failed"
fi
T_ARRAY=$(date +%s.%N)
say "array $JOB done ($(elapsed "$T_UP" "$T_ARRAY") s)"
for i in $(seq 1 "$SHARDS"); do
    grep -q "\"shard\":{\"index\":$i,\"count\":$SHARDS," "$WORK/shards/$i.json" \
        || die "task $i did not run shard $i/$SHARDS: $(head -c 300 "$WORK/shards/$i.json")"
done

MERGE_RC=0
"$TWIN" validate merge --json "$WORK"/shards/*.json >"$WORK/merged.json" || MERGE_RC=$?
[ $MERGE_RC -le 1 ] || die "twin validate merge failed (exit $MERGE_RC)"
WHOLE_RC=0
"$TWIN" validate --scenario "$SCENARIO" --seeds "$SEEDS" --json >"$WORK/whole.json" || WHOLE_RC=$?
[ $WHOLE_RC -le 1 ] || die "the unsharded twin validate failed (exit $WHOLE_RC)"
T_END=$(date +%s.%N)

# The reports without their timings: mpc_step_us is an object of numbers and arrays (no nested
# object), wall_time_s a number.
untimed() { sed -E 's/"mpc_step_us":\{[^}]*\},?//; s/,?"wall_time_s":[^,}]*//' "$1"; }
untimed "$WORK/merged.json" >"$WORK/merged.untimed.json"
untimed "$WORK/whole.json" >"$WORK/whole.untimed.json"
RUNS=$(grep -o '"runs":[0-9]*' "$WORK/whole.json")
FAILED=$(grep -o '"seed":[0-9]*' "$WORK/whole.json" | wc -l)
say "times: Slurm up $(elapsed "$T0" "$T_UP") s, array $(elapsed "$T_UP" "$T_ARRAY") s, merge + unsharded run $(elapsed "$T_ARRAY" "$T_END") s, total $(elapsed "$T0" "$T_END") s"
if [ $MERGE_RC -eq $WHOLE_RC ] && cmp -s "$WORK/merged.untimed.json" "$WORK/whole.untimed.json"; then
    say "OK: the merge of $SHARDS shards equals the unsharded run ($RUNS, $FAILED failed seeds, exit $WHOLE_RC both)"
    exit 0
fi
say "MISMATCH: merge exit $MERGE_RC, unsharded exit $WHOLE_RC; reports differ:"
diff <(tr ',' '\n' <"$WORK/merged.untimed.json") <(tr ',' '\n' <"$WORK/whole.untimed.json") >&2 || true
exit 3
