#!/usr/bin/env bash
# What a farm run costs against one run: a one-node Slurm cluster (tests/farm/slurm.sh) runs
# `psi run CONFIG --shard auto` as a job array of SHARDS tasks, one CPU each, and the same config
# runs once on this machine. Every shard reads the inputs and factors the domain again; the
# bench measures that set-up as the CPU time of a one-frame run minus one frame's share.
#
#   benches/farm.sh [SHARDS] [RUNS]      (default 4 shards, 3 runs of each)
#
# Configs: the bundled configs/bar.toml (48 frames, EXR + PNG previews), and dt-elephant
# (42,321 vertices, 96 frames, PLY only) from $PSI_DATA or ../shared/data when present. It
# builds the release binary (or uses $PSI). Per run it prints wall-clock and CPU (user + sys)
# seconds; wall of the array is from submission to the end of its last task (the job scripts
# stamp their start and end), which leaves out sbatch --wait's polling delay (it looks 2, 10,
# 42 … s after submission), printed apart.
set -euo pipefail
cd "$(dirname "$0")/.."
shards=${1:-4}
runs=${2:-3}

if [ -z "${PSI:-}" ]; then
    cargo build --release --quiet --bin psi
    PSI=$PWD/target/release/psi
fi
export PSI
bash tests/farm/slurm.sh check

work=$(mktemp -d /tmp/psi-farm-bench.XXXXXX)
cluster=$work/cluster
trap 'bash tests/farm/slurm.sh stop "$cluster"; rm -rf "$work"' EXIT

t0=$(date +%s.%N)
bash tests/farm/slurm.sh start "$cluster" >/dev/null
t1=$(date +%s.%N)
export SLURM_CONF=$cluster/slurm.conf
awk -v a="$t0" -v b="$t1" -v n="$(nproc)" 'BEGIN { printf "cluster: one node, %d CPUs, up in %.2f s\n", n, b - a }'

# One shard: stamps its start and end and its CPU time into $work/tasks/JOB_TASK.
cat >"$work/task.sh" <<'EOF'
#!/usr/bin/env bash
set -eu
start=$(date +%s.%N)
TIMEFORMAT='%U %S'
cpu=$({ time "$PSI" run "$1" --out "$2" --shard auto --threads "${SLURM_CPUS_PER_TASK:-1}" -q 2>&3; } 3>&2 2>&1)
echo "$start $(date +%s.%N) $cpu" >"$3/${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
EOF
chmod +x "$work/task.sh"

# `measure CMD…`: prints "wall cpu" of one command (seconds; cpu = user + sys).
measure() {
    local TIMEFORMAT='%R %U %S' line
    line=$({ time "$@" >/dev/null 2>&3; } 3>&2 2>&1)
    awk '{ printf "%.3f %.3f\n", $1, $2 + $3 }' <<<"$line"
}

bench() {
    local name=$1 config=$2 frames=$3
    local out=$work/out
    echo
    echo "$name: $frames frames, $shards shards of one CPU each, against one run"
    printf '%-4s %8s %8s %9s %9s %8s %9s %8s %8s %9s %8s\n' run "1 wall" "1 CPU" "1thr CPU" \
        "1 frame" "set-up" "frame ms" "N wall" "N CPU" "N - 1thr" "wait"
    for ((r = 1; r <= runs; r++)); do
        rm -rf "$out"
        read -r one_wall one_cpu < <(measure "$PSI" run "$config" --out "$out/one" -q)
        read -r _ thr_cpu < <(measure "$PSI" run "$config" --out "$out/thr" --threads 1 -q)
        read -r _ frame_cpu < <(measure "$PSI" run "$config" --out "$out/frame" --frames 0 --threads 1 -q)
        rm -rf "$out/thr" "$out/frame" "$work/tasks"
        mkdir -p "$work/tasks"
        local submit done
        submit=$(date +%s.%N)
        sbatch --wait --quiet --array=1-"$shards" --cpus-per-task=1 \
            --output="$cluster/jobs/%x-%A_%a.out" "$work/task.sh" "$config" "$out/sharded" "$work/tasks"
        done=$(date +%s.%N)
        # Sharded wall: submission to the last task's end; CPU: the tasks' sum.
        read -r n_wall n_cpu < <(cat "$work"/tasks/* | awk -v s="$submit" \
            '{ if ($2 > last) last = $2; cpu += $3 + $4 } END { printf "%.3f %.3f\n", last - s, cpu }')
        # A frame's CPU from the one-thread run; the set-up is what a one-frame run costs more.
        awk -v r="$r" -v w1="$one_wall" -v c1="$one_cpu" -v t="$thr_cpu" -v f1="$frame_cpu" \
            -v F="$frames" -v nw="$n_wall" -v nc="$n_cpu" -v s="$submit" -v d="$done" 'BEGIN {
                frame = (t - f1) / (F - 1)
                printf "%-4s %8.2f %8.2f %9.2f %9.3f %8.3f %9.1f %8.2f %8.2f %9.2f %8.1f\n",
                    r, w1, c1, t, f1, f1 - frame, 1000 * frame, nw, nc, nc - t, d - s
            }'
        diff -r "$out/one/frames" "$out/sharded/frames" >/dev/null || {
            echo "farm bench: the shards' frames differ from one run's" >&2
            exit 1
        }
    done
    echo "(seconds; 1 = one run with every core, 1thr = with one thread, 1 frame = --frames 0 with"
    echo " one thread; set-up = 1 frame - a frame; frame = (1thr - 1 frame) / (frames - 1); N = the"
    echo " array, N - 1thr its extra CPU; wait = until sbatch --wait returned; CPU = user + sys)"
}

bench "configs/bar.toml" "$PWD/configs/bar.toml" 48

data=${PSI_DATA:-$PWD/../shared/data}
set_dir=$data/dt-elephant-poses
if [ -f "$set_dir/elephant-poses.obj" ] && [ -f "$set_dir/1.obj" ]; then
    cat >"$work/elephant.toml" <<EOF
[models]
rest = "$set_dir/elephant-poses.obj"
pose = "$set_dir/1.obj"

[sequence]
frames = 96

[output]
dir = "out"
mesh = ["ply"]
EOF
    bench "dt-elephant (42,321 vertices)" "$work/elephant.toml" 96
else
    echo
    echo "skipped: dt-elephant-poses not found under $data (set PSI_DATA)"
fi
