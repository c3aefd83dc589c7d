#!/bin/bash
# Cluster template: one rank per GPU. Use it on a Slurm cluster with the
# site's MPI (install distsph without the `mpi` extra so mpi4py loads it).
# Edit nodes/GPUs, the module line and the case, then: sbatch launch/slurm.sbatch
#SBATCH --job-name=distsph
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=12:00:00
set -euo pipefail
# module load openmpi cuda        # site specific
CASE=${CASE:-cases/solitary_e.toml}
OUT=${OUT:-runs/$SLURM_JOB_ID}
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-$PWD/.warp-cache}
# Each rank picks cuda:<node-local rank>; checkpoints every 30 min of wall time.
srun python -m distsph.cli run "$CASE" --out "$OUT" --set output.checkpoint_wall=1800
# Continue after a time-out:  srun python -m distsph.cli run --restart "$OUT"
