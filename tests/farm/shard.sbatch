#!/bin/sh
# One shard of a psi run in a Slurm job array: each task writes the frames of its position in
# the array (`--shard auto`), into one shared output folder.
#
#   sbatch --array=1-8 --wait tests/farm/shard.sbatch CONFIG OUT [psi run options...]
#
# PSI names the psi binary (default: psi on PATH). A task uses the CPUs Slurm gives it.
#SBATCH --job-name=psi-shard
#SBATCH --cpus-per-task=1
#SBATCH --time=30
set -eu
config=$1
out=$2
shift 2
exec "${PSI:-psi}" run "$config" --out "$out" --shard auto --threads "${SLURM_CPUS_PER_TASK:-1}" -q "$@"
